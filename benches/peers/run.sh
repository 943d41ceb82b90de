#!/bin/sh
# Runs the SciPy peer (scipy_peer.py) in a local venv under target/, installing SciPy with
# pip on first use. Argument: the input file of benches/c/fitted_flux.c.
set -e
here=$(dirname "$0")
venv="$here/../../target/peers-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >&2
    "$venv/bin/pip" install --quiet numpy scipy >&2
fi
exec "$venv/bin/python" "$here/scipy_peer.py" "$@"
