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
The functions are also the discretisation that python/benches/peers.py gives its peers.
"""
import json
import sys
import time
from typing import NamedTuple

import numpy as np
import scipy
import scipy.sparse
from scipy.integrate import solve_ivp


class Problem(NamedTuple):
    """The contents of an input file."""

    n: int
    rtol: float
    atol: float
    tend: float
    tout: np.ndarray
    a: np.ndarray
    t: np.ndarray
    inv_w: np.ndarray
    x0: np.ndarray


def read_problem(path):
    """The Problem in the input file at `path`."""
    with open(path) as f:
        values = f.read().split()
    n, rtol, atol, tend, nout = int(values[0]), float(values[1]), float(values[2]), float(values[3]), int(values[4])
    data = np.array(values[5:], dtype=float)
    a, t = data[:n - 1], data[n - 1:2 * n - 2]
    inv_w, x0 = 1.0 / data[2 * n - 2:3 * n - 2], data[3 * n - 2:4 * n - 2]
    tout = data[4 * n - 2:4 * n - 2 + nout]
    return Problem(n, rtol, atol, tend, tout, a, t, inv_w, x0)


def rhs_of(p):
    """f(τ, X) of the fitted-flux discretisation."""
    a, t, inv_w = p.a, p.t, p.inv_w

    def rhs(_tau, x):
        flux = -a * (x[1:] - x[:-1]) - t * (1.0 - 4.0 * x[:-1] * x[1:])
        dx = np.empty_like(x)
        dx[:-1] = -flux
        dx[1:] += flux
        dx[-1] = flux[-1]
        return dx * inv_w

    return rhs


def t_eval(p):
    """The output times in [0, tend), then tend."""
    return np.append(p.tout[(p.tout >= 0.0) & (p.tout < p.tend)], p.tend)


def solve(p, method, rtol, atol, times=None):
    """solve_ivp with `method` ("BDF" with the tridiagonal sparsity, or "LSODA" banded), reporting
    at `times` (default: `t_eval(p)`)."""
    extra = {"jac_sparsity": scipy.sparse.diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(p.n, p.n))} \
        if method == "BDF" else {"lband": 1, "uband": 1}
    return solve_ivp(rhs_of(p), (0.0, p.tend), p.x0, method=method, rtol=rtol, atol=atol, t_eval=t_eval(p) if times is None else times, **extra)


def main():
    if sys.argv[1] == "--check":
        try:
            import sksundae
            sundae = sksundae.__version__
        except ImportError:
            sundae = None
        print(json.dumps({"scipy": scipy.__version__, "sksundae": sundae}))
        return
    p = read_problem(sys.argv[1])
    methods = sys.argv[2:] or ["BDF", "LSODA"]
    rhs = rhs_of(p)
    # The output times after 0 and before tend, then tend: X(0) is the input, not a result.
    times = np.append(p.tout[(p.tout > 0.0) & (p.tout < p.tend)], p.tend)
    for method in methods:
        wall, cpu = time.perf_counter(), time.process_time()
        if method == "CVODE-band":
            result = cvode_band(rhs, p.x0, times, p.rtol, p.atol)
        else:
            sol = solve(p, method, p.rtol, p.atol, times)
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
