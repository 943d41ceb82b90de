#!/usr/bin/env bash
# One-command set-up on Debian 12: installs what the build needs if it is missing, then
#   ./setup.sh run [grainsort args]   builds and runs the main job (default: `run` on the embedded scene)
#   ./setup.sh test                   checks formatting, lints, docs and links, then runs the whole test
#                                     suite (Rust; the Python wheel, its pytest suite and notebooks; the
#                                     Python API reference) and, as root, scripts/wheel-check.sh in a
#                                     clean venv and scripts/slurm-check.sh on a local SLURM
#   ./setup.sh wheel                  builds dist/grainsort-VERSION-TAGS.whl, a binary wheel for baseline
#                                     x86-64 with Debian's SUNDIALS libraries and their licence inside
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

# A virtual environment under target/ for the Python side: building the wheel, its tests, the
# notebooks and the API reference. Packages are installed only when one is missing.
tools_venv() {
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
    local tools=(maturin auditwheel patchelf wheel numpy pytest pandas matplotlib nbclient nbformat ipykernel pdoc)
    missing() { "$venv/bin/python" -c "import importlib.util as u, sys; sys.exit(any(u.find_spec(m) is None for m in sys.argv[1:]))" "$@"; }
    missing "${tools[@]}" || "$venv/bin/pip" install --quiet --disable-pip-version-check "${tools[@]}"
    # Optional: the executor test on a Dask LocalCluster is skipped without it.
    missing distributed || "$venv/bin/pip" install --quiet --disable-pip-version-check "dask[distributed]" ||
        echo "setup: dask.distributed did not install; its test will be skipped" >&2
}

# The wheel a user installs without Rust or SUNDIALS: maturin builds the extension for baseline
# x86-64 (RUSTFLAGS replaces .cargo/config.toml's x86-64-v3: a wheel travels to older machines) in
# its own target directory, so that it never invalidates the x86-64-v3 build of target/release;
# auditwheel copies the SUNDIALS libraries it links into grainsort.libs/ with the run path of the
# extension pointing there, under the most widely installable manylinux tag those libraries allow;
# SUNDIALS' licence (BSD-3-Clause, Debian's copyright file of each library's package) goes into the
# wheel's .dist-info/licenses. The result replaces any earlier wheel in dist/.
build_wheel() {
    tools_venv
    local venv=$PWD/target/python-venv work=target/wheel
    rm -rf "$work/raw" "$work/repaired" "$work/unpacked"
    PATH="$venv/bin:$PATH" RUSTFLAGS="-C target-cpu=x86-64" CARGO_TARGET_DIR=$work \
        "$venv/bin/maturin" build --quiet --release -m python/Cargo.toml --compatibility linux --auditwheel skip \
        --out "$work/raw"
    PATH="$venv/bin:$PATH" "$venv/bin/auditwheel" repair --wheel-dir "$work/repaired" "$work"/raw/grainsort-*.whl \
        >"$work/auditwheel.log" 2>&1 || { cat "$work/auditwheel.log" >&2; exit 1; }
    "$venv/bin/python" -m wheel unpack --dest "$work/unpacked" "$work"/repaired/grainsort-*.whl >/dev/null
    local root info libs lib pkg
    root=$(echo "$work"/unpacked/grainsort-*)
    info=$(echo "$root"/grainsort-*.dist-info)
    libs=$(find "$root/grainsort.libs" -name 'libsundials_*' | sort)
    [ -n "$libs" ] || { echo "setup: the repaired wheel holds no SUNDIALS library" >&2; exit 1; }
    # One copyright file per Debian source package (all the libraries come from `sundials`).
    mkdir -p "$info/licenses"
    for lib in $libs; do
        # auditwheel names the copy libsundials_cvodes-HASH.so.6.4.1 after libsundials_cvodes.so.6.4.1.
        lib=$(basename "$lib" | sed -E 's/-[0-9a-f]{8}(\.so)/\1/')
        pkg=$(dpkg-query -S "*/$lib" | head -1 | cut -d: -f1)
        src=$(dpkg-query -W -f='${source:Package}' "$pkg")
        if [ -f "$info/licenses/$src.copyright" ]; then
            cmp -s "/usr/share/doc/$pkg/copyright" "$info/licenses/$src.copyright" ||
                { echo "setup: $pkg's copyright differs from its source package's" >&2; exit 1; }
        else
            cp "/usr/share/doc/$pkg/copyright" "$info/licenses/$src.copyright"
            sed -i "/^License-Expression:/a License-File: licenses/$src.copyright" "$info/METADATA"
        fi
    done
    mkdir -p dist
    rm -f dist/grainsort-*.whl
    "$venv/bin/python" -m wheel pack --dest-dir dist "$root" >/dev/null
    ls dist/grainsort-*.whl
}

# The Python package's tests, on the wheel that `./setup.sh wheel` builds, installed as a user
# installs it: one release build serves the tests and scripts/wheel-check.sh.
python_tests() {
    build_wheel
    local venv=target/python-venv
    "$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps dist/grainsort-*.whl
    # The tests that check Python against the command line find it here (cargo test built it).
    GRAINSORT=$PWD/target/debug/grainsort "$venv/bin/python" -m pytest -q python/tests
    # The API reference from the docstrings and the .pyi, as `cargo doc` is for Rust: any warning fails.
    rm -rf target/python-doc
    "$venv/bin/python" -W error -m pdoc --docformat restructuredtext -o target/python-doc grainsort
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
        scripts/check-links.py --self-test
        scripts/check-links.py
        cargo test "$@"
        python_tests
        # The wheel in a clean venv, with the system's SUNDIALS hidden when run as root.
        if [ $# -eq 0 ]; then GRAINSORT=target/debug/grainsort scripts/wheel-check.sh; fi
        # The SLURM job scripts on a real single-node SLURM (about two minutes), as root only.
        if [ $# -eq 0 ] && [ "$(id -u)" -eq 0 ]; then
            GRAINSORT=target/debug/grainsort scripts/slurm-check.sh
        elif [ $# -eq 0 ]; then
            echo "setup: scripts/slurm-check.sh skipped: it needs root (sudo scripts/slurm-check.sh)" >&2
        fi
        ;;
    wheel)
        build_wheel
        ;;
    *)
        echo "usage: ./setup.sh run [grainsort args] | ./setup.sh test | ./setup.sh wheel" >&2
        exit 2
        ;;
esac
