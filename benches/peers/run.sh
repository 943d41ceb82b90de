#!/bin/sh
# Runs the Python peers (scipy_peer.py) in a local venv under target/, installing SciPy, and
# scikit-sundae where pip can install it, on first use. Arguments: those of scipy_peer.py.
set -e
here=$(dirname "$0")
venv="$here/../../target/peers-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >&2
    "$venv/bin/pip" install --quiet numpy scipy >&2
    "$venv/bin/pip" install --quiet scikit-sundae >&2 || echo "scikit-sundae did not install" >&2
fi
exec "$venv/bin/python" "$here/scipy_peer.py" "$@"
