#!/bin/sh
# The Python side of `cargo bench --bench python` (benches/python.rs), in a virtual environment
# under target/ with the peers installed: `run.sh install` (re)builds and installs the package
# there, `run.sh MODE ARGS…` runs bench.py.
set -e
here=$(cd "$(dirname "$0")" && pwd)
root="$here/../.."
venv="$root/target/python-bench-venv"
if [ "$1" = install ]; then
    [ -x "$venv/bin/python" ] || python3 -m venv "$venv" >&2
    "$venv/bin/pip" install --quiet --disable-pip-version-check maturin numpy scipy scikit-sundae >&2
    PATH="$venv/bin:$PATH" "$venv/bin/pip" install --quiet --disable-pip-version-check --no-build-isolation \
        --force-reinstall --no-deps "$root/python" >&2
    exit 0
fi
exec "$venv/bin/python" "$here/bench.py" "$@"
