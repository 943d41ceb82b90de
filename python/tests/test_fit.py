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


GRAINS = {"diameter_a": 0.006, "diameter_b": 0.005, "density_a": 2650.0, "density_b": 2500.0, "depth": 0.055}


def centroid_file(tmp_path, scene, name="centroids.csv"):
    """The centroids of a run of `scene` at τ > 0, as a data file without sigma."""
    c = grainsort.simulate(scene).centroids
    path = tmp_path / name
    rows = "\n".join(
        f"{t!r},{a!r},{b!r}" for t, a, b in zip(c["tau"][1:].tolist(), c["z_a"][1:].tolist(), c["z_b"][1:].tolist())
    )
    path.write_text("tau,z_a,z_b\n" + rows + "\n")
    return path


def test_a_parameter_the_data_cannot_see_is_left_at_its_start(tmp_path):
    # Issue 22, item 4: c_M does not move the dry model's centroids.
    path = centroid_file(tmp_path, SCENE)
    result = grainsort.fit(SCENE, data=[path], free=["max_concentration", "alpha"], overrides={"alpha": 1.2})
    c_m = result["params"]["max_concentration"]
    assert c_m["identifiable"] is False and c_m["estimate"] == c_m["start"] == 0.586
    assert c_m["std_error"] is None and c_m["ci95"] == [None, None]
    assert result["status"] == "not-identifiable" and result["converged"] is False
    assert result["correlation"][0] == [None, None]
    assert result["params"]["alpha"]["identifiable"] is True
    assert abs(result["params"]["alpha"]["estimate"] - 1.0) < 1e-4
    assert any("max_concentration is not identifiable" in w for w in result["warnings"])


def test_every_scene_handed_back_is_simulated_as_it_is(tmp_path):
    # Issue 22, item 6: fit()['scene'] and a Run's summary['scene'] were refused by simulate
    # (None for grains or domain, the default ratios beside grains).
    for scene in (SCENE, {**SCENE, "grains": GRAINS}, {**SCENE, "model": "wet"}):
        path = centroid_file(tmp_path, scene)
        result = grainsort.fit(scene, data=[path], free=["alpha"], overrides={"alpha": 1.2})
        again = grainsort.simulate(result["scene"])
        assert again.summary["scene"]["alpha"] == result["params"]["alpha"]["estimate"]
        run = grainsort.simulate(scene)
        rerun = grainsort.simulate(run.summary["scene"])
        assert rerun.t_progress == run.t_progress
        assert None not in run.summary["scene"].values()
        grainsort.simulate(grainsort.steady(scene).scene)
    with_grains = grainsort.simulate({**SCENE, "grains": GRAINS}).summary
    assert "size_ratio" not in with_grains["scene"]
    assert with_grains["ratios"]["size_ratio"] == pytest.approx(1.2)


def test_a_repeated_sensitivity_parameter_is_refused_as_fit_refuses_it(tmp_path):
    # Issue 22, item 13: params=['alpha', 'alpha'] wrote every row twice.
    with pytest.raises(grainsort.SceneError, match="alpha twice"):
        grainsort.sensitivity(SCENE, params=["alpha", "alpha"])
    path = centroid_file(tmp_path, SCENE)
    with pytest.raises(grainsort.SceneError, match="alpha is given twice"):
        grainsort.fit(SCENE, data=[path], free=["alpha", "alpha"])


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
