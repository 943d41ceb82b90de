#!/usr/bin/env bash
# One-command set-up on Debian 12: installs what the build needs if it is missing, then
#   ./setup.sh run [grainsort args]   builds and runs the main job (default: `run` on the embedded scene)
#   ./setup.sh test                   checks formatting, lints and docs, then runs the whole test suite
#                                     (Rust, then the Python package's pytest suite) and, as root,
#                                     scripts/slurm-check.sh on a local SLURM
set -euo pipefail
cd "$(dirname "$0")"

# `dpkg -s` also succeeds for a removed package whose configuration files remain.
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'; }
need=()
installed libsundials-dev || need+=(libsundials-dev)
installed libclang-dev || need+=(libclang-dev)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
if ((${#need[@]})); then
    echo "setup: installing ${need[*]} with apt-get" >&2
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi

# The Python package, installed as a user installs it (`pip install ./python`) into a virtual
# environment under target/, and its tests. --no-build-isolation reuses the environment's maturin
# and the workspace's target/ rather than fetching a build environment each time.
python_tests() {
    local venv=target/python-venv
    if [ ! -x "$venv/bin/python" ]; then
        if ! python3 -m venv "$venv" 2>/dev/null; then
            rm -rf "$venv"
            echo "setup: installing python3-venv with apt-get" >&2
            $sudo apt-get update -qq
            DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends python3-venv >/dev/null
            python3 -m venv "$venv"
        fi
    fi
    "$venv/bin/pip" install --quiet --disable-pip-version-check maturin numpy pytest pandas
    # maturin is found on PATH.
    PATH="$PWD/$venv/bin:$PATH" "$venv/bin/pip" install --quiet --disable-pip-version-check --no-build-isolation \
        --force-reinstall --no-deps ./python
    "$venv/bin/python" -m pytest -q python/tests
}

mode="${1:-run}"
[ $# -gt 0 ] && shift
case "$mode" in
    run)
        [ $# -gt 0 ] || set -- run
        exec cargo run --release --quiet --bin grainsort -- "$@"
        ;;
    test)
        # One style and no warnings gate the tests, the Python binding's included.
        cargo fmt --all --check
        cargo clippy --workspace --all-targets --quiet -- -D warnings
        RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --quiet
        cargo test "$@"
        python_tests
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
