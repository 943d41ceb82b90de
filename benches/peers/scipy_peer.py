"""Python peers of the benchmarks on grainsort's finite-volume discretisation: SciPy's
solve_ivp BDF with jac_sparsity and LSODA with lband/uband, and scikit-sundae's CVODE with
SUNDIALS' band solver (its difference-quotient band Jacobian) when scikit-sundae is installed.
Usage: scipy_peer.py FILE [METHOD...], FILE the input file of benches/c/fitted_flux.c:
n rtol atol tend nout, 2A and A tanh(Delta) per face, the cell weights W, X(0) and the output
times; METHODs from BDF, LSODA, CVODE-band (default: BDF and LSODA), each run once in turn.
`scipy_peer.py --check` prints the versions of SciPy and scikit-sundae (null if missing).

Prints one JSON object per method: method, wall_seconds, cpu_seconds, nfev, njev, nlu, nsteps
(None where the solver does not report it), success, x (X(tend)), and t and xs: the output
times before tend and tend itself, with X at each.
"""
import json
import sys
import time

import numpy as np
import scipy
import scipy.sparse
from scipy.integrate import solve_ivp


def main():
    if sys.argv[1] == "--check":
        try:
            import sksundae
            sundae = sksundae.__version__
        except ImportError:
            sundae = None
        print(json.dumps({"scipy": scipy.__version__, "sksundae": sundae}))
        return
    with open(sys.argv[1]) as f:
        values = f.read().split()
    methods = sys.argv[2:] or ["BDF", "LSODA"]
    n, rtol, atol, tend, nout = int(values[0]), float(values[1]), float(values[2]), float(values[3]), int(values[4])
    data = np.array(values[5:], dtype=float)
    a, t = data[:n - 1], data[n - 1:2 * n - 2]
    inv_w, x0 = 1.0 / data[2 * n - 2:3 * n - 2], data[3 * n - 2:4 * n - 2]
    tout = data[4 * n - 2:4 * n - 2 + nout]

    def rhs(_tau, x):
        flux = -a * (x[1:] - x[:-1]) - t * (1.0 - 4.0 * x[:-1] * x[1:])
        dx = np.empty_like(x)
        dx[:-1] = -flux
        dx[1:] += flux
        dx[-1] = flux[-1]
        return dx * inv_w

    sparsity = scipy.sparse.diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(n, n))
    t_eval = np.append(tout[(tout > 0.0) & (tout < tend)], tend)
    for method in methods:
        wall, cpu = time.perf_counter(), time.process_time()
        if method == "CVODE-band":
            result = cvode_band(rhs, x0, t_eval, rtol, atol)
        else:
            extra = {"jac_sparsity": sparsity} if method == "BDF" else {"lband": 1, "uband": 1}
            sol = solve_ivp(rhs, (0.0, tend), x0, method=method, rtol=rtol, atol=atol, t_eval=t_eval, **extra)
            result = {
                "nfev": int(sol.nfev), "njev": int(sol.njev), "nlu": int(sol.nlu), "nsteps": None,
                "success": bool(sol.success), "t": sol.t.tolist(), "xs": sol.y.T.tolist(),
            }
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        if result is None:
            continue
        result.update({"method": method, "wall_seconds": wall, "cpu_seconds": cpu})
        result["x"] = result["xs"][-1] if result["xs"] else []
        print(json.dumps(result))


def cvode_band(rhs, x0, t_eval, rtol, atol):
    """scikit-sundae's CVODE (BDF, band linear solver), or None when it is not installed."""
    try:
        from sksundae.cvode import CVODE
    except ImportError:
        print("scikit-sundae is not installed", file=sys.stderr)
        return None

    def f(tau, x, dx):
        dx[:] = rhs(tau, x)

    solver = CVODE(f, method="BDF", rtol=rtol, atol=atol, linsolver="band", lband=1, uband=1,
                   max_num_steps=1_000_000)
    sol = solver.solve(np.append(0.0, t_eval), x0)
    ys = np.asarray(sol.y)[1:]
    return {
        "nfev": int(sol.nfev), "njev": int(sol.njev), "nlu": None, "nsteps": None,
        "success": bool(sol.success), "t": np.asarray(sol.t)[1:].tolist(), "xs": ys.tolist(),
    }


if __name__ == "__main__":
    main()
