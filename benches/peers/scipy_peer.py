"""SciPy peer of the work-precision benchmark: solve_ivp BDF with jac_sparsity and LSODA
with lband/uband on grainsort's finite-volume discretisation. Usage: scipy_peer.py FILE, the
input file of benches/c/fitted_flux.c: n rtol atol tend nout, 2A and A tanh(Delta) per face,
the cell weights W, X(0) and the output times.

Prints one JSON object per method: method, wall_seconds, nfev, njev, nlu, success, x (X(tend)).
"""
import json
import sys
import time

import numpy as np
import scipy.sparse
from scipy.integrate import solve_ivp


def main():
    with open(sys.argv[1]) as f:
        values = f.read().split()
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
    t_eval = np.append(tout[(tout >= 0.0) & (tout < tend)], tend)
    for method, extra in [("BDF", {"jac_sparsity": sparsity}), ("LSODA", {"lband": 1, "uband": 1})]:
        start = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, tend), x0, method=method, rtol=rtol, atol=atol, t_eval=t_eval, **extra)
        wall = time.perf_counter() - start
        print(json.dumps({
            "method": method, "wall_seconds": wall, "nfev": int(sol.nfev), "njev": int(sol.njev),
            "nlu": int(sol.nlu), "success": bool(sol.success), "x": sol.y[:, -1].tolist(),
        }))


if __name__ == "__main__":
    main()
