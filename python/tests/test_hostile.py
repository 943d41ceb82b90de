"""Inputs that crashed the interpreter (a segfault, an abort) are SceneErrors naming their field.

Each runs in a child interpreter, so that a crash fails its test instead of killing pytest: the
child prints the exception it got, and exits 0 only when that was a SceneError.
"""

import subprocess
import sys
import textwrap

import pytest

CHILD = """
import sys
import grainsort
try:
{body}
except grainsort.SceneError as e:
    print("SceneError:", e)
    sys.exit(0)
except BaseException as e:
    print(type(e).__name__ + ":", e)
    sys.exit(3)
print("accepted")
sys.exit(4)
"""


def refused(body):
    """The one-line SceneError the child got for `body`; fails on a crash or anything else."""
    code = CHILD.format(body=textwrap.indent(textwrap.dedent(body), "    "))
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert child.returncode == 0, f"exit {child.returncode}: {child.stdout}{child.stderr[-2000:]}"
    lines = child.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("SceneError: "), child.stdout
    return lines[0]


CASES = [
    # A dict that contains itself, through a nested dict, a list, or the overrides.
    ("d = {'grid': {}}; d['grid']['x'] = d; grainsort.simulate(d)", ["`grid.x`", "contains itself"]),
    ("l = []; l.append(l); grainsort.simulate({'time': {'outputs': l}})", ["`time.outputs[0]`", "contains itself"]),
    ("o = {}; o['a'] = [o]; grainsort.simulate(overrides=o)", ["`a[0]`", "contains itself"]),
    ("s = {'axes': {}}; s['axes']['slope_deg'] = [s]; grainsort.sweep(s)", ["`axes.slope_deg[0]`", "contains itself"]),
    # Nesting far beyond any scene's.
    (
        "l = [1.0]\nfor _ in range(10000):\n    l = [l]\ngrainsort.simulate({'time': {'outputs': l}})",
        ["`time.outputs[0]", "nested deeper than 16"],
    ),
    (
        "d = {}\nfor _ in range(100000):\n    d = {'x': d}\ngrainsort.sweep({'base': d, 'axes': {'slope_deg': [20.0]}})",
        ["`base.x.x", "nested deeper than 16"],
    ),
    # tolist() that never gives plain values, directly or inside its lists.
    (
        "class T:\n    def tolist(self):\n        return T()\ngrainsort.simulate({'slope_deg': T()})",
        ["`slope_deg`", "`tolist()` gave a T"],
    ),
    (
        "class T:\n    def tolist(self):\n        return [T()]\ngrainsort.simulate(overrides={'time.outputs': T()})",
        ["`time.outputs", "nested deeper than 16"],
    ),
    # A tolist() that empties the dict being read does not change what is read.
    (
        "d = {'slope_deg': None, 'alpha': 1.0}\n"
        "class T:\n    def tolist(self):\n        d.clear()\n        return 20.0\n"
        "d['slope_deg'] = T(); d['grid'] = {'cells': 1}\ngrainsort.simulate(d)",
        ["`grid.cells`"],
    ),
    # Sizes that would be multiplied (or copied) before validation.
    ("grainsort.simulate(overrides={'time.outputs': [0.0] * 20_000_001})", ["`time.outputs`", "a list of 20000001 items: at most 10000000 values in all"]),
    ("grainsort.simulate({'model': 'w' * 100_000})", ["`model`", "a str of 100000 characters"]),
    ("grainsort.simulate({'k' * 5000: 1})", ["a str of 5000 characters", "at most 4096 bytes"]),
    ("grainsort.simulate({(0,) * 10**6: 1})", ["keys are str, not (0, 0, 0", "…"]),
    (
        "grainsort.sweep({'axes': {'slope_deg': {'from': 20.0, 'to': 30.0, 'count': 1000000},"
        " 'alpha': {'from': 0.5, 'to': 2.0, 'count': 1000000}}})",
        ["slope_deg (1000000) × alpha (1000000)", "1000000000000 scenes", "more than the 10000000"],
    ),
    ("grainsort.sweep({'axes': {'slope_deg': {'from': 1, 'to': 2, 'count': 10**12}}})", ["`count`", "[1, 10000000]"]),
    ("grainsort.simulate('/dev/zero')", ["/dev/zero", "more than the 268435456"]),
]


@pytest.mark.parametrize("body, names", CASES, ids=[f"case{i}" for i in range(len(CASES))])
def test_a_hostile_input_is_a_scene_error_not_a_crash(body, names):
    line = refused(body)
    for name in names:
        assert name in line, f"{name!r} not in {line!r}"


def test_numpy_values_still_convert():
    np = pytest.importorskip("numpy")
    import grainsort

    run = grainsort.simulate(
        {"slope_deg": np.float32(22.0), "grid": {"cells": np.int64(20)}, "time": {"end": 10.0, "outputs": np.linspace(0, 10, 3)}}
    )
    assert run.z.size == 20 and list(run.tau) == [0.0, 5.0, 10.0]
    # A value shared by two fields is no cycle.
    shared = [0.0, 5.0, 10.0]
    records = grainsort.sweep({"base": {"grid": {"cells": 20}, "time": {"end": 10.0, "outputs": shared}},
                               "axes": {"time.outputs": [shared]}})
    assert records[0]["status"] == "ok"
