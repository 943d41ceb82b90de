"""The Python side of `cargo bench --bench python` (benches/python.rs), which writes
docs/benchmarks/python.md from what this prints (one JSON object a line).

    bench.py overhead OVERRIDES_JSON REPEATS
        grainsort.simulate(overrides=…): one warm-up call, then the fastest of REPEATS calls.
    bench.py calls OVERRIDES_JSON K
        K calls and nothing else, for instruction counts (valgrind's callgrind).
    bench.py peers INPUT OVERRIDES_JSON RTOL…
        For each relative tolerance (atol = 1e-3 rtol): seconds and error of grainsort.simulate
        and of the peers a Python user would pick, all on the fitted-flux discretisation in INPUT
        (written by benches/common/mod.rs, read by benches/peers/scipy_peer.py): SciPy's
        solve_ivp BDF with jac_sparsity and LSODA with lband = uband = 1, and scikit-sundae's
        CVODE with its band linear solver (difference-quotient band Jacobian). The error is
        max over the outputs of |z_A − z_A,ref|, the reference grainsort at rtol 1e-12.
"""

import json
import pathlib
import sys
import time

import numpy as np

import grainsort

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benches" / "peers"))
import scipy_peer  # noqa: E402


def fastest(call, repeats):
    """The fastest of `repeats` calls, seconds, and the last result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        best = min(best, time.perf_counter() - start)
    return best, result


def overhead(overrides, repeats):
    grainsort.simulate(overrides=overrides)
    seconds, run = fastest(lambda: grainsort.simulate(overrides=overrides), repeats)
    print(json.dumps({"seconds": seconds, "steps": run.stats["steps"]}))


class Centroid:
    """z_A of a profile of X on the reference run's grid (docs/model.md §4)."""

    def __init__(self, run, problem):
        self.z = run.z
        self.conc = run.c_a[0] + run.c_b[0]
        # Dry scenes: w = 1, so the cell weights W of the input file are the cell widths.
        self.width = 1.0 / problem.inv_w
        self.r3 = run.summary["scene"]["size_ratio"] ** -3

    def z_a(self, x):
        a = 1.0 + 2.0 * x
        c_a = self.conc * a / (a + (1.0 - 2.0 * x) * self.r3)
        m = c_a * self.width
        return (m * self.z).sum(axis=-1) / m.sum(axis=-1)


def peers(path, overrides, rtols):
    p = scipy_peer.read_problem(path)
    ref = grainsort.simulate(overrides={**overrides, "solver.rtol": 1e-12, "solver.atol": 1e-15})
    centroid = Centroid(ref, p)
    z_ref = centroid.z_a(ref.x)
    if ref.tau.size != p.tout.size or np.abs(ref.tau - scipy_peer.t_eval(p)).max() > 0:
        raise SystemExit("the scene's output times are not the input file's")

    def error(states):
        """States are rows at the output times."""
        return float(np.abs(centroid.z_a(states) - z_ref).max())

    def grainsort_run(rtol):
        run = grainsort.simulate(overrides={**overrides, "solver.rtol": rtol, "solver.atol": 1e-3 * rtol})
        return run.x, run.stats["steps"]

    def scipy_run(method):
        def solve(rtol):
            sol = scipy_peer.solve(p, method, rtol, 1e-3 * rtol)
            if not sol.success:
                raise RuntimeError(sol.message)
            return sol.y.T, None
        return solve

    tools = {"grainsort": grainsort_run, "SciPy BDF": scipy_run("BDF"), "SciPy LSODA": scipy_run("LSODA")}
    try:
        from sksundae.cvode import CVODE

        rhs = scipy_peer.rhs_of(p)

        def into(t, y, yp):
            yp[:] = rhs(t, y)

        def sundae(rtol):
            solver = CVODE(into, method="BDF", linsolver="band", lband=1, uband=1, rtol=rtol, atol=1e-3 * rtol,
                           max_num_steps=10**7)
            sol = solver.solve(scipy_peer.t_eval(p), p.x0)
            if not sol.success:
                raise RuntimeError(sol.message)
            return sol.y, None

        tools["scikit-sundae CVODE band"] = sundae
    except ImportError as e:
        print(json.dumps({"tool": "scikit-sundae CVODE band", "missing": str(e)}))

    for rtol in rtols:
        for name, tool in tools.items():
            try:
                seconds, (states, steps) = fastest(lambda: tool(rtol), 1)
                if seconds < 1.0:
                    seconds = min(seconds, fastest(lambda: tool(rtol), 3)[0])
            except Exception as e:  # noqa: BLE001 - a peer that fails is reported, not fatal
                print(json.dumps({"tool": name, "rtol": rtol, "failed": str(e)}))
                continue
            print(json.dumps({"tool": name, "rtol": rtol, "seconds": seconds, "error": error(states),
                              "steps": steps}), flush=True)


def main():
    mode = sys.argv[1]
    if mode == "overhead":
        overhead(json.loads(sys.argv[2]), int(sys.argv[3]))
    elif mode == "calls":
        for _ in range(int(sys.argv[3])):
            grainsort.simulate(overrides=json.loads(sys.argv[2]))
    elif mode == "peers":
        peers(sys.argv[2], json.loads(sys.argv[3]), [float(r) for r in sys.argv[4:]])
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main()
