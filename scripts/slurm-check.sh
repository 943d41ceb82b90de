#!/usr/bin/env bash
# Runs `grainsort slurm`'s job scripts on a real SLURM: a single-node cluster on this machine
# (Debian's slurm-wlm and munge, installed with apt-get if missing), with its daemons on the
# loopback address only and everything they write in a temporary directory.
#
#   1. The array job of a 24-scene sweep in 4 shards, then its merge job: every scene exactly
#      once, equal (keys, figures, run folders) to a local `grainsort sweep` of the same file.
#   2. Again into a new directory, with one array task cancelled (scancel) while it runs, then
#      both scripts submitted again: complete, nothing doubled, equal to the local sweep.
#   3. The daemons it started are stopped by pid, and the temporary directory removed.
#
# `scripts/slurm-check.sh --bench [SWEEP.toml]` instead times a sweep (default: the 10 000 scenes
# of benches/sweep/sweep.toml) as 4 array tasks of one core each plus the merge, against one
# local `grainsort sweep --jobs 2`, for docs/benchmarks/sweep.md.
#
# Needs root: it installs packages and runs slurmctld and slurmd, which run jobs as any user.
# GRAINSORT=path/to/grainsort to use a built binary; else it builds the debug one.
# Exits 0 only when every check holds; the closing line is then `slurm-check: 2 passed, 0 failed`.
set -euo pipefail
cd "$(dirname "$0")/.."
started=$(date +%s)
bench=""
if [ "${1:-}" = --bench ]; then
    bench=$(realpath "${2:-benches/sweep/sweep.toml}")
fi
fail() {
    echo "slurm-check: FAILED: $*" >&2
    exit 1
}
if [ "$(id -u)" -ne 0 ]; then
    echo "slurm-check: needs root (it installs slurm-wlm and munge and starts slurmctld, slurmd and munged)" >&2
    exit 2
fi

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'; }
need=()
for p in slurmctld slurmd slurm-client munge jq; do installed "$p" || need+=("$p"); done
if ((${#need[@]})); then
    echo "slurm-check: installing ${need[*]} with apt-get" >&2
    apt-get update -qq
    # Debian's images forbid starting services from packages (policy-rc.d); nothing is started.
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi
if [ -z "${GRAINSORT:-}" ]; then
    cargo build -q --bin grainsort
    GRAINSORT=$PWD/target/debug/grainsort
fi
GRAINSORT=$(realpath "$GRAINSORT")

tmp=$(mktemp -d /tmp/grainsort-slurm.XXXXXX)
pids=()
cleanup() {
    local pid
    for pid in "${pids[@]}"; do
        kill "$pid" 2>/dev/null || true
    done
    for pid in "${pids[@]}"; do
        wait "$pid" 2>/dev/null || true
    done
    rm -rf "$tmp"
}
trap cleanup EXIT

# munge: a key of our own, a socket in $tmp.
dd if=/dev/urandom of="$tmp/munge.key" bs=1024 count=1 status=none
chmod 0400 "$tmp/munge.key"
munged --foreground --force --socket="$tmp/munge.socket" --key-file="$tmp/munge.key" \
    --pid-file="$tmp/munged.pid" --log-file="$tmp/munged.log" --seed-file="$tmp/munged.seed" \
    >>"$tmp/munged.log" 2>&1 &
pids+=($!)

cpus=$(nproc)
mkdir -p "$tmp/state" "$tmp/spool"
cat >"$tmp/slurm.conf" <<EOF
ClusterName=grainsort-check
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
# Bind to the loopback address, not to every address of the machine.
CommunicationParameters=NoCtldInAddrAny,NoInAddrAny
AuthType=auth/munge
AuthInfo=socket=$tmp/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
ReturnToService=2
SchedulerType=sched/backfill
KillWait=5
MinJobAge=600
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=check Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$tmp/slurm.conf
for _ in $(seq 50); do [ -S "$tmp/munge.socket" ] && break; sleep 0.1; done
[ -S "$tmp/munge.socket" ] || fail "munged did not start: $(cat "$tmp/munged.log" 2>/dev/null)"
slurmctld -D -f "$SLURM_CONF" >>"$tmp/slurmctld.log" 2>&1 &
pids+=($!)
slurmd -D -N localhost -f "$SLURM_CONF" >>"$tmp/slurmd.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
    sinfo -h -N -o '%T' 2>/dev/null | grep -q -E '^(idle|mixed|allocated)' && break
    sleep 0.2
done
sinfo -h -N -o '%T' | grep -q -E '^idle' ||
    fail "the node did not come up: $(tail -3 "$tmp/slurmctld.log" "$tmp/slurmd.log")"

if [ -n "$bench" ]; then
    echo "slurm-check: load average $(cut -d' ' -f1-3 /proc/loadavg) before"
    t0=$(date +%s.%N)
    "$GRAINSORT" -q sweep "$bench" --jobs 2 --out "$tmp/bench-local" >/dev/null || fail "the local sweep failed"
    t1=$(date +%s.%N)
    "$GRAINSORT" slurm "$bench" --shards 4 --out "$tmp/bench" --time 01:00:00 --partition check >/dev/null
    array=$(sbatch --parsable "$tmp/bench/slurm/array.sh")
    merge=$(sbatch --parsable --dependency=afterany:"${array%%;*}" "$tmp/bench/slurm/merge.sh")
    while [ -n "$(squeue -h -j "${array%%;*},${merge%%;*}" -o %i)" ]; do sleep 0.2; done
    t2=$(date +%s.%N)
    n=$(wc -l <"$tmp/bench-local/results.jsonl")
    [ "$(jq -r .key "$tmp/bench/results.jsonl" | sort -u | wc -l)" -eq "$n" ] || fail "the SLURM sweep is incomplete"
    merged=$(grep -h -o 'merged .*' "$tmp"/bench/slurm/logs/merge-*.out || true)
    echo "slurm-check: load average $(cut -d' ' -f1-3 /proc/loadavg) after; $merged"
    awk -v n="$n" -v a="$t0" -v b="$t1" -v c="$t2" 'BEGIN {
        printf "slurm-check: %d scenes: one process --jobs 2 %.1f s (%.0f scenes/s); 4 SLURM tasks + merge %.1f s (%.0f scenes/s), ratio %.2f\n",
            n, b - a, n / (b - a), c - b, n / (c - b), (c - b) / (b - a) }'
    exit 0
fi

# 24 scenes of about a second each.
cat >"$tmp/check.toml" <<'EOF'
[base]
[base.grid]
cells = 3000
[base.time]
end = 5e4
output_count = 10
[base.output]
profiles = "final"
[axes]
slope_deg = { from = 16.0, to = 21.0, count = 6 }
size_ratio = [1.1, 1.2, 1.3, 1.4]
EOF
"$GRAINSORT" -q sweep "$tmp/check.toml" --jobs "$cpus" --out "$tmp/local" >/dev/null || fail "the local sweep failed"

# Waits until none of the jobs given is pending or running.
wait_jobs() {
    for _ in $(seq 600); do
        [ -z "$(squeue -h -j "$1" -o %i 2>/dev/null)" ] && return 0
        sleep 0.5
    done
    fail "jobs $1 did not finish"
}
# Submits the array and the merge job as `grainsort slurm` says; prints both job ids.
submit() {
    local line array merge
    line=$(grep -E '^jid=\$\(sbatch' "$1/submit.txt")
    array=$(sbatch --parsable "$1/slurm/array.sh")
    array=${array%%;*}
    merge=$(sbatch --parsable --dependency=afterany:"$array" "$1/slurm/merge.sh")
    [[ $line == *"--dependency=afterany:"*"$1/slurm/merge.sh"* ]] || fail "unexpected submit line: $line"
    echo "$array ${merge%%;*}"
}
# Every scene once, equal to the local sweep but for times.
same_as_local() {
    local doubled
    doubled=$(jq -r .key "$1/results.jsonl" | sort | uniq -d)
    [ -z "$doubled" ] || fail "$1: scenes recorded twice: $doubled"
    diff <(jq -c -S 'del(.wall_seconds, .finished)' "$1/results.jsonl" | sort) \
        <(jq -c -S 'del(.wall_seconds, .finished)' "$tmp/local/results.jsonl" | sort) >/dev/null ||
        fail "$1/results.jsonl differs from the local sweep"
    for d in $(jq -r .run_dir "$1/results.jsonl"); do
        [ -f "$1/$d/summary.json" ] || fail "$1/$d has no summary.json"
    done
}
generate() {
    "$GRAINSORT" slurm "$tmp/check.toml" --shards 4 --out "$1" --time 00:20:00 --cpus-per-task 1 \
        --partition check >"$1.txt" || fail "grainsort slurm failed"
    mv "$1.txt" "$1/submit.txt"
}

# 1. Array and merge.
generate "$tmp/one"
read -r array merge < <(submit "$tmp/one")
wait_jobs "$array,$merge"
same_as_local "$tmp/one"
echo "slurm-check: 1. array job $array (4 tasks) and merge job $merge: 24 scenes, each once, as the local sweep"

# 2. A task cancelled while it runs, then everything submitted again. On an idle machine a
# task can end between the moment it is seen running and the cancel: then try once more.
for attempt in 1 2 3; do
    rm -rf "$tmp/two"
    generate "$tmp/two"
    read -r array merge < <(submit "$tmp/two")
    for _ in $(seq 600); do
        state=$(squeue -h -j "${array}_2" -o %T 2>/dev/null || true)
        [ "$state" = RUNNING ] && [ -s "$tmp/two/shards/2/results.jsonl" ] && break
        sleep 0.05
    done
    [ "$state" = RUNNING ] || fail "task ${array}_2 never ran (state: ${state:-gone})"
    scancel "${array}_2"
    wait_jobs "$array,$merge"
    before=$(jq -r .key "$tmp/two/results.jsonl" 2>/dev/null | wc -l)
    [ "$before" -lt 24 ] && break
    [ "$attempt" -lt 3 ] || fail "task ${array}_2 ended before it could be cancelled, three times"
done
read -r array2 merge2 < <(submit "$tmp/two")
wait_jobs "$array2,$merge2"
same_as_local "$tmp/two"
echo "slurm-check: 2. task ${array}_2 cancelled while running ($before of 24 scenes merged), resubmitted as $array2 and $merge2: complete, nothing doubled"

cleanup
trap - EXIT
echo "slurm-check: 3. daemons stopped, $tmp removed; $(($(date +%s) - started)) s in all"
echo "slurm-check: 2 passed, 0 failed"
