#!/usr/bin/env bash
# Reruns the recorded benchmarks, one after the other, each writing its output whole into
# docs/benchmarks/runs/NAME.txt under a header that says the date, the commit, the command, the
# machine and its load average before and after. The pages of docs/benchmarks/ take their figures
# from these files (the generated pages are also rewritten by their benchmark itself).
#
#   scripts/benchmarks.sh              every benchmark below, about 2 hours on 2 cores
#   scripts/benchmarks.sh sweep fit    only those
#   scripts/benchmarks.sh --list       the names, each with its command
#
# The C comparisons need the -O2 SUNDIALS build, which it makes first when missing
# (benches/c/build-sundials.sh); `slurm` needs root and is left out of the default set. Run it on
# a quiet machine: every figure is a ratio measured side by side in one run, but a busy machine
# still moves the ratios by up to 30 %.
set -euo pipefail
cd "$(dirname "$0")/.."

names=(work-precision peers equal-error rust-modules kernels python sweep verify sensitivity fit downstream)
declare -A command=(
    [work-precision]="cargo bench --bench work_precision"
    [peers]="WP_PEERS_ONLY=1 cargo bench --bench work_precision"
    [equal-error]="cargo bench --bench equal_error"
    [rust-modules]="cargo bench --bench rust_modules"
    [kernels]="cargo bench --bench kernels -- ns_per_cell_step"
    [python]="cargo bench --bench python"
    [sweep]="cargo bench --bench sweep"
    [verify]="cargo bench --bench verify"
    [sensitivity]="cargo bench --bench sensitivity"
    [fit]="cargo bench --bench fit"
    [downstream]="cargo bench --bench downstream"
    [slurm]="cargo build --release && GRAINSORT=target/release/grainsort scripts/slurm-check.sh --bench"
)

if [[ "${1:-}" == "--list" ]]; then
    for name in "${names[@]}" slurm; do
        printf '%-15s %s\n' "$name" "${command[$name]}"
    done
    exit 0
fi
chosen=("$@")
[[ ${#chosen[@]} -gt 0 ]] || chosen=("${names[@]}")
for name in "${chosen[@]}"; do
    if [[ -z "${command[$name]:-}" ]]; then
        echo "benchmarks.sh: no benchmark named '$name' (scripts/benchmarks.sh --list names them)" >&2
        exit 2
    fi
done

commit="$(git rev-parse --short HEAD)"
git diff --quiet HEAD -- src benches python build.rs Cargo.toml || commit="$commit with uncommitted changes"
mkdir -p docs/benchmarks/runs
failed=0
for name in "${chosen[@]}"; do
    case "$name" in
        equal-error | rust-modules) bash benches/c/build-sundials.sh ;;
    esac
    out="docs/benchmarks/runs/$name.txt"
    echo "benchmarks.sh: $name: ${command[$name]} > $out"
    start=$(date +%s)
    {
        echo "# $name"
        echo "date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
        echo "commit: $commit"
        echo "command: ${command[$name]}"
        echo "machine: $(nproc) cores, $(uname -srm), load average $(cut -d' ' -f1-3 /proc/loadavg)"
        echo
    } > "$out.part"
    if bash -c "${command[$name]}" >> "$out.part" 2>&1; then
        status=0
    else
        status=$?
    fi
    {
        echo
        echo "exit $status after $(( $(date +%s) - start )) s, load average $(cut -d' ' -f1-3 /proc/loadavg)"
    } >> "$out.part"
    mv "$out.part" "$out"
    if [[ $status -ne 0 ]]; then
        echo "benchmarks.sh: $name failed (exit $status): see $out" >&2
        failed=1
    fi
done
exit $failed
