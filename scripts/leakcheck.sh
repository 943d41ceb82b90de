#!/usr/bin/env bash
# Valgrind memcheck over a normal run, a failing run (solver.max_steps = 5, which ends
# with CV_TOO_MUCH_WORK and partial results), a clustered run and a sensitivity run (CVODES'
# sensitivities, and the max norm): none may leak (definitely or indirectly lost) memory, in
# particular no SUNDIALS object. Exits non-zero on any leak or memory error.
# Usage: scripts/leakcheck.sh            (needs valgrind: apt-get install valgrind)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --quiet --bin grainsort
bin=target/debug/grainsort
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
memcheck() {
    valgrind --quiet --leak-check=full --show-leak-kinds=definite,indirect \
        --errors-for-leak-kinds=definite,indirect --error-exitcode=99 "$@"
}
echo "== normal run"
memcheck "$bin" run --quiet --out "$out/ok" --set grid.cells=50 --set time.end=3000 --set time.output_count=5
echo "== failing run (max_steps = 5)"
set +e
memcheck "$bin" run --quiet --out "$out/fail" --set grid.cells=50 --set solver.max_steps=5
rc=$?
set -e
if [ "$rc" -ne 1 ]; then
    echo "expected exit code 1 (a solver failure), got $rc" >&2
    exit 1
fi
test -s "$out/fail/summary.json" || { echo "the failing run kept no summary" >&2; exit 1; }
echo "== stress scene with a clustered grid"
memcheck "$bin" run --quiet --out "$out/clustered" --set slope_deg=12 --set grid.cells=100 \
    --set grid.spacing=clustered --set time.end=1e12 --set time.stop_at_steady=1e-6 --set time.output_count=5
echo "== sensitivities (two parameters, max norm; and adams with its fixed-point iteration)"
memcheck "$bin" sensitivity --quiet --out "$out/sens" --params slope_deg,mean_x --set grid.cells=50 \
    --set time.end=3000 --set time.output_count=5 --set solver.norm=max
memcheck "$bin" sensitivity --quiet --out "$out/sens-adams" --params restitution --set grid.cells=30 \
    --set time.end=500 --set time.output_count=5 --set solver.method=adams
echo "no leaks"
