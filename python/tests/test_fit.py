"""grainsort.fit: parameters recovered from data made by grainsort.simulate at known values."""

import numpy as np
import pytest

import grainsort

SCENE = {"grid": {"cells": 40}, "time": {"end": 3000.0, "output_count": 30},
         "solver": {"rtol": 1e-8, "atol": 1e-11}}


def test_alpha_is_recovered_from_noisy_centroids(tmp_path):
    truth = grainsort.simulate(SCENE, overrides={"alpha": 1.3})
    c = truth.centroids
    rng = np.random.default_rng(7)
    sigma = 2e-4
    keep = slice(1, None, 2)  # τ > 0, every other output: 15 times, 30 data values
    z_a = c["z_a"][keep] + rng.normal(0.0, sigma, c["z_a"][keep].size)
    z_b = c["z_b"][keep] + rng.normal(0.0, sigma, c["z_b"][keep].size)
    path = tmp_path / "centroids.csv"
    rows = "\n".join(f"{t!r},{a!r},{b!r},{sigma!r}" for t, a, b in zip(c["tau"][keep].tolist(), z_a.tolist(), z_b.tolist()))
    path.write_text("tau,z_a,z_b,sigma\n" + rows + "\n")

    result = grainsort.fit(SCENE, data=[path], free=["alpha"])  # starts from the default α = 1
    estimate = result["params"]["alpha"]
    assert result["converged"] and result["data_points"] == 30
    assert estimate["start"] == 1.0
    assert abs(estimate["estimate"] - 1.3) < 3 * estimate["std_error"], estimate
    assert estimate["ci95"][0] < estimate["estimate"] < estimate["ci95"][1]
    assert result["scene"]["alpha"] == estimate["estimate"]


def test_a_bad_data_file_is_a_scene_error_naming_it(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("tau,z_a,z_b\n100.0,nan,0.4\n")
    with pytest.raises(grainsort.SceneError, match="bad.csv"):
        grainsort.fit(SCENE, data=[path], free=["alpha"])
    with pytest.raises(grainsort.SceneError, match="free"):
        grainsort.fit(SCENE, data=[path], free=["colour"])


def test_one_file_and_one_parameter_may_be_given_alone(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("tau,z_a,z_b\n100.0,nan,0.4\n")
    # A str or a path is one file, not a sequence of characters ("Can't extract `str` to `Vec`").
    for data in (path, str(path)):
        with pytest.raises(grainsort.SceneError, match="bad.csv"):
            grainsort.fit(SCENE, data=data, free="alpha")
    for bad, says in [(3, "data: expected a path"), ([3], "data: expected a path"), (["x"] * 1025, "at most 1024")]:
        with pytest.raises(grainsort.SceneError, match=says):
            grainsort.fit(SCENE, data=bad, free="alpha")
    with pytest.raises(grainsort.SceneError, match="free: unknown parameter `colour`"):
        grainsort.fit(SCENE, data=path, free="colour")
