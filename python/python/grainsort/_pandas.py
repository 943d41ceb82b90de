"""Run.to_pandas: a run's arrays as tidy pandas DataFrames (pandas is optional)."""

from typing import NamedTuple

import numpy as np


class Frames(NamedTuple):
    """The DataFrames of a run.

    ``profiles``: one row per kept output time and cell, columns tau, z, x, c_a, c_b.
    ``centroids``: one row per output time, columns tau, z_a, z_b, progress.
    """

    profiles: "pandas.DataFrame"  # noqa: F821
    centroids: "pandas.DataFrame"  # noqa: F821


def run_frames(run):
    """The Frames of ``run``; ImportError when pandas is not installed."""
    try:
        import pandas
    except ImportError as e:
        raise ImportError(
            "Run.to_pandas needs pandas, which grainsort does not install: pip install pandas"
        ) from e
    rows, cells = run.x.shape
    profiles = pandas.DataFrame(
        {
            "tau": np.repeat(run.tau, cells),
            "z": np.tile(run.z, rows),
            "x": run.x.ravel(),
            "c_a": run.c_a.ravel(),
            "c_b": run.c_b.ravel(),
        }
    )
    centroids = pandas.DataFrame({k: run.centroids[k] for k in ("tau", "z_a", "z_b", "progress")})
    return Frames(profiles, centroids)
