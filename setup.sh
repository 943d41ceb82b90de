#!/usr/bin/env bash
# One-command set-up on Debian 12: installs what the build needs if it is missing, then
#   ./setup.sh run [grainsort args]   builds and runs the main job (default: `run` on the embedded scene)
#   ./setup.sh test                   checks formatting, lints and docs, then runs the whole test suite
#                                     and, as root, scripts/slurm-check.sh on a local SLURM
set -euo pipefail
cd "$(dirname "$0")"

# `dpkg -s` also succeeds for a removed package whose configuration files remain.
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'; }
need=()
installed libsundials-dev || need+=(libsundials-dev)
installed libclang-dev || need+=(libclang-dev)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
if ((${#need[@]})); then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    echo "setup: installing ${need[*]} with apt-get" >&2
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi

mode="${1:-run}"
[ $# -gt 0 ] && shift
case "$mode" in
    run)
        [ $# -gt 0 ] || set -- run
        exec cargo run --release --quiet --bin grainsort -- "$@"
        ;;
    test)
        # One style and no warnings gate the tests.
        cargo fmt --all --check
        cargo clippy --all-targets --quiet -- -D warnings
        RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --quiet
        cargo test "$@"
        # The SLURM job scripts on a real single-node SLURM (about two minutes), as root only.
        if [ $# -eq 0 ] && [ "$(id -u)" -eq 0 ]; then
            GRAINSORT=target/debug/grainsort scripts/slurm-check.sh
        elif [ $# -eq 0 ]; then
            echo "setup: scripts/slurm-check.sh skipped: it needs root (sudo scripts/slurm-check.sh)" >&2
        fi
        ;;
    *)
        echo "usage: ./setup.sh run [grainsort args] | ./setup.sh test" >&2
        exit 2
        ;;
esac
