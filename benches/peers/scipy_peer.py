"""SciPy peer of the work-precision benchmark: solve_ivp BDF with jac_sparsity and LSODA
with lband/uband on grainsort's finite-volume discretisation (the same input as
benches/c/cvode_band.c: n rtol atol tend nout, 1/W, 2A, A tanh(Delta), X(0)).

Prints one JSON object per method: method, wall_seconds, nfev, njev, nlu, success, x (X(tend)).
"""
import json
import sys
import time

import numpy as np
import scipy.sparse
from scipy.integrate import solve_ivp


def main():
    values = sys.stdin.read().split()
    n, rtol, atol, tend, nout = int(values[0]), float(values[1]), float(values[2]), float(values[3]), int(values[4])
    data = np.array(values[5:], dtype=float)
    inv_w, a, t, x0 = data[:n], data[n:2 * n - 1], data[2 * n - 1:3 * n - 2], data[3 * n - 2:4 * n - 2]

    def rhs(_tau, x):
        flux = -a * (x[1:] - x[:-1]) - t * (1.0 - 4.0 * x[:-1] * x[1:])
        dx = np.empty_like(x)
        dx[:-1] = -flux
        dx[1:] += flux
        dx[-1] = flux[-1]
        return dx * inv_w

    sparsity = scipy.sparse.diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(n, n))
    t_eval = np.linspace(0.0, tend, nout + 1)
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
