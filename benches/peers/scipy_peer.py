"""SciPy peer of the work-precision benchmark: solve_ivp BDF with jac_sparsity and LSODA
with lband/uband on grainsort's finite-volume discretisation. Usage: scipy_peer.py FILE, the
input file of benches/c/fitted_flux.c: n rtol atol tend nout, 2A and A tanh(Delta) per face,
the cell weights W, X(0) and the output times.

Prints one JSON object per method: method, wall_seconds, nfev, njev, nlu, success, x (X(tend)).
The functions are also the discretisation that python/benches/peers.py gives its peers.
"""
import json
import sys
import time
from typing import NamedTuple

import numpy as np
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


def solve(p, method, rtol, atol):
    """solve_ivp with `method` ("BDF" with the tridiagonal sparsity, or "LSODA" banded)."""
    extra = {"jac_sparsity": scipy.sparse.diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(p.n, p.n))} \
        if method == "BDF" else {"lband": 1, "uband": 1}
    return solve_ivp(rhs_of(p), (0.0, p.tend), p.x0, method=method, rtol=rtol, atol=atol, t_eval=t_eval(p), **extra)


def main():
    p = read_problem(sys.argv[1])
    for method in ["BDF", "LSODA"]:
        start = time.perf_counter()
        sol = solve(p, method, p.rtol, p.atol)
        wall = time.perf_counter() - start
        print(json.dumps({
            "method": method, "wall_seconds": wall, "nfev": int(sol.nfev), "njev": int(sol.njev),
            "nlu": int(sol.nlu), "success": bool(sol.success), "x": sol.y[:, -1].tolist(),
        }))


if __name__ == "__main__":
    main()
