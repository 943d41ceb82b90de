#!/usr/bin/env bash
# Installs the binary wheel (dist/grainsort-*.whl, from `./setup.sh wheel`) as a user without
# Rust or SUNDIALS would, and runs a scene with it:
#
#   1. a fresh virtual environment; `pip install dist/grainsort-*.whl` with PATH stripped of
#      Rust (no cargo, no rustc) and of the repository's tools;
#   2. `ldd` on the installed extension: every SUNDIALS library it needs resolves inside the
#      environment (grainsort.libs/), none in the system;
#   3. as root, in a private mount namespace (`unshare -m`) where every system SUNDIALS library
#      is hidden (an empty file bound over it), the default scene through grainsort.simulate(),
#      compared with `grainsort run` of the command line (GRAINSORT, default target/debug/grainsort):
#      the same number of steps, and t_0.99 and the final centroids within 1e-9 relative. The
#      wheel is built for baseline x86-64 and the command line for x86-64-v3, whose band solve
#      rounds once where the baseline rounds twice (fused multiply-adds), so the two agree to
#      rounding, not to the bit (docs/benchmarks/python.md measures by how much).
#   Where no private mount namespace can be had (not root, or a container that refuses it), 3 runs
#   the scene with the system libraries in place (ldd has shown they are not used) and says so.
#
# `scripts/wheel-check.sh --bench` instead measures the wheel (size, install time into a fresh
# venv with and without pip's cache, import time) and the default scene from the wheel against
# the build from source, for docs/benchmarks/python.md.
#
# Exits 0 only when every check holds; the closing line is then `wheel-check: 3 passed, 0 failed`.
set -euo pipefail
cd "$(dirname "$0")/.."
bench=""
[ "${1:-}" = --bench ] && bench=1
fail() {
    echo "wheel-check: FAILED: $*" >&2
    exit 1
}
shopt -s nullglob
wheels=(dist/grainsort-*.whl)
[ ${#wheels[@]} -eq 1 ] || fail "expected one dist/grainsort-*.whl (./setup.sh wheel), found ${#wheels[@]}"
wheel=$(realpath "${wheels[0]}")
GRAINSORT=$(realpath "${GRAINSORT:-target/debug/grainsort}")
[ -x "$GRAINSORT" ] || fail "no command line at $GRAINSORT (cargo build, or GRAINSORT=path)"

tmp=$(mktemp -d /tmp/grainsort-wheel.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
# A user's PATH: the system's directories only, so neither cargo nor rustc is found.
clean_path=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
for tool in cargo rustc maturin; do
    ! PATH=$clean_path command -v "$tool" >/dev/null || fail "$tool is on the clean PATH ($(PATH=$clean_path command -v "$tool"))"
done
python=$(python3 -c 'import sys; print(sys.executable)')
python=$(realpath "$python")

# 1. A fresh environment, the wheel and NumPy from the package index.
fresh() {
    "$python" -m venv "$1"
    local t0 t1
    t0=$(date +%s.%N)
    env -i PATH="$1/bin:$clean_path" HOME="$tmp" "$1/bin/pip" install --quiet --disable-pip-version-check $2 "$wheel"
    t1=$(date +%s.%N)
    awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }'
}
seconds=$(fresh "$tmp/venv" "")
echo "wheel-check: 1. $(basename "$wheel") installed into a fresh venv without Rust on PATH in $seconds s"

# 2. The extension's SUNDIALS libraries are the wheel's.
site=$("$tmp/venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
ext=$(echo "$site"/grainsort/_grainsort*.so)
[ -f "$ext" ] || fail "no extension in $site/grainsort"
# `libsundials_cvodes-HASH.so.6.4.1 => /…/grainsort/../grainsort.libs/… (0x…)`: where each resolved.
resolved=$(ldd "$ext" | awk '/sundials/ { print $3 }')
[ -n "$resolved" ] || fail "ldd shows no SUNDIALS library: $(ldd "$ext")"
libs=$(realpath "$site/grainsort.libs")
for lib in $resolved; do
    [ "$(dirname "$(realpath "$lib")")" = "$libs" ] || fail "a SUNDIALS library resolves outside the venv: $lib"
done
echo "wheel-check: 2. ldd: all $(echo "$resolved" | wc -w) SUNDIALS libraries resolve in the venv's grainsort.libs"

# 3. The default scene from the wheel, against the command line.
"$GRAINSORT" -q run --out "$tmp/cli" >/dev/null || fail "grainsort run failed"
cat >"$tmp/scene.py" <<'EOF'
import json, sys
import grainsort
run = grainsort.simulate()
cli = json.load(open(sys.argv[1]))
mine = {"steps": run.stats["steps"], "t_0.99": run.t_progress[0.99],
        "z_a": run.centroids["z_a"][-1], "z_b": run.centroids["z_b"][-1]}
theirs = {"steps": cli["stats"]["steps"], "t_0.99": cli["t_progress"]["0.99"],
          "z_a": cli["final_centroids"]["z_a"], "z_b": cli["final_centroids"]["z_b"]}
worst = max(abs(mine[k] / theirs[k] - 1) for k in ("t_0.99", "z_a", "z_b"))
print(f"{grainsort.__file__}: {mine}; command line: {theirs}; largest relative difference {worst:.1e}")
sys.exit(0 if mine["steps"] == theirs["steps"] and worst <= 1e-9 else 1)
EOF
run_scene() {
    env -i PATH="$tmp/venv/bin:$clean_path" HOME="$tmp" "$tmp/venv/bin/python" "$tmp/scene.py" "$tmp/cli/summary.json"
}
if [ "$(id -u)" -eq 0 ] && unshare -m --propagation private true 2>/dev/null; then
    export -f run_scene
    export tmp clean_path
    hidden=$(find /usr/lib /usr/local/lib /lib -name 'libsundials_*.so*' -type f 2>/dev/null | sort -u)
    # In the namespace only: each system SUNDIALS library becomes an empty file, which the
    # loader cannot load, so a run that reached one would fail.
    out=$(unshare -m --propagation private bash -c '
        set -e
        for f in '"$(echo $hidden)"'; do mount --bind /dev/null "$f"; done
        [ ! -s /usr/lib/x86_64-linux-gnu/libsundials_cvodes.so.6 ]
        run_scene' 2>&1) || fail "the scene with the system SUNDIALS hidden: $out"
    echo "wheel-check: 3. with $(echo "$hidden" | wc -w) system SUNDIALS files hidden (unshare -m): $out"
else
    out=$(run_scene 2>&1) || fail "the scene: $out"
    echo "wheel-check: 3. (no private mount namespace here: not root, or unshare -m refused; the system SUNDIALS libraries stay visible, and ldd showed they are not used) $out"
fi

if [ -n "$bench" ]; then
    echo "wheel-check: load average $(cut -d' ' -f1-3 /proc/loadavg)"
    echo "wheel-check: wheel $(basename "$wheel"), $(stat -c %s "$wheel") bytes;" \
        "installed $(du -sk --apparent-size "$site/grainsort" "$site/grainsort.libs" | awk '{s += $1} END {print s}') KiB"
    cold=$(fresh "$tmp/cold" --no-cache-dir)
    warm=$(fresh "$tmp/warm" "")
    echo "wheel-check: install into a fresh venv: $cold s without pip's cache (NumPy downloaded), $warm s with it"
    for k in 1 2 3 4 5; do
        "$tmp/venv/bin/python" -X importtime -c 'import grainsort' 2>&1 | tail -1
    done | awk -F'|' '{ gsub(/ /, "", $2); t = $2 / 1e6; if (NR == 1 || t < best) best = t }
        END { printf "wheel-check: import grainsort (NumPy comes at the first call), fastest of 5: %.3f s\n", best }'
    for k in 1 2 3 4 5; do
        "$tmp/venv/bin/python" -X importtime -c 'import numpy' 2>&1 | tail -1
    done | awk -F'|' '{ gsub(/ /, "", $2); t = $2 / 1e6; if (NR == 1 || t < best) best = t }
        END { printf "wheel-check: import numpy alone, fastest of 5: %.3f s\n", best }'
    # The wheel against the build from source (SOURCE_VENV: a venv with `pip install ./python`).
    source=${SOURCE_VENV:-target/python-source-venv}
    if [ -x "$source/bin/python" ]; then
        "$tmp/venv/bin/python" python/benches/wheel.py "$tmp/venv/bin/python" "$source/bin/python" |
            sed 's/^/wheel-check: /'
    else
        echo "wheel-check: no $source (python3 -m venv $source && $source/bin/pip install ./python): wheel against source skipped"
    fi
    echo "wheel-check: load average $(cut -d' ' -f1-3 /proc/loadavg) at the end"
fi
echo "wheel-check: 3 passed, 0 failed"
