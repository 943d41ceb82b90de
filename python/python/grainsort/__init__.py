"""grainsort: vertical sorting of two-grain mixtures in steep collisional flows.

Solves the Larcher-Jenkins kinetic-theory sorting equation (dry, or water-carried with a
linear concentration profile) by well-balanced finite volumes and SUNDIALS CVODE, as the
``grainsort`` command line does, and returns NumPy arrays::

    import grainsort
    run = grainsort.simulate({"slope_deg": 20})
    run.x            # X at run.tau (rows) x run.z (cells)
    run.t_progress   # {0.5: ..., 0.9: ..., 0.95: ..., 0.99: ...}

``simulate`` integrates in time, ``steady`` gives the closed-form sorted state, ``sweep``
runs a parameter study in parallel (on grainsort's threads or on any
``concurrent.futures.Executor``: a process pool, Dask, MPI), ``sensitivity`` a run with the derivatives of its results
with respect to the physical parameters, ``fit`` calibrates parameters to measured profiles or
centroid histories. Scenes are dicts with the keys of a TOML scene file (see
the README's table), the path of such a file, or None for the default scene.
"""

from grainsort._grainsort import (
    AccuracyError,
    EstimateError,
    Run,
    SceneError,
    Sensitivity,
    SolverError,
    Steady,
    __version__,
    fit,
    sensitivity,
    simulate,
    steady,
    sundials_version,
)
from grainsort._sweep import sweep

__all__ = [
    "AccuracyError",
    "EstimateError",
    "Run",
    "SceneError",
    "Sensitivity",
    "SolverError",
    "Steady",
    "__version__",
    "fit",
    "sensitivity",
    "simulate",
    "steady",
    "sundials_version",
    "sweep",
]
