"""grainsort.simulate and grainsort.steady: numbers against the library's documented values,
closed forms and conservation, and the scene forms against one another."""

import math
import pathlib

import numpy as np
import pytest

import grainsort

ROOT = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_TOML = ROOT / "scenes" / "default.toml"


def same_run(a, b):
    """Two runs gave the same numbers (everything but the wall time)."""
    for name in ("tau", "z", "x", "c_a", "c_b"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("tau", "z_a", "z_b", "progress"):
        np.testing.assert_array_equal(a.centroids[name], b.centroids[name], err_msg=name)
    assert a.t_progress == b.t_progress
    strip = lambda s: {k: v for k, v in s.items() if k != "wall_seconds"}  # noqa: E731
    assert strip(a.summary) == strip(b.summary)


def test_default_scene_reaches_99_percent_at_the_documented_time():
    # docs/model.md and the command line: t_0.99 = 1477 for the default scene (25°, N = 200).
    # Without time.end the default scene runs to the steady state.
    run = grainsort.simulate()
    assert run.stop_reason == "steady-state"
    assert run.t_progress[0.99] == pytest.approx(1477, rel=0.01)
    assert sorted(run.t_progress) == [0.5, 0.9, 0.95, 0.99]
    assert run.summary["t_progress"]["0.99"] == run.t_progress[0.99]
    # Progress is p = (z_A − z_A(0)) / (z_A(∞) − z_A(0)): 0 at the start, 1 at the end, here
    # within the steady stop's max |X − X∞| ≤ 7.1e-5.
    p = run.centroids["progress"]
    assert p[0] == 0.0 and 0.999 < p[-1] <= 1.0
    k = np.searchsorted(run.centroids["tau"], run.t_progress[0.99])
    assert p[k - 1] < 0.99 <= p[k]


def test_arrays_have_the_documented_shapes_and_types():
    run = grainsort.simulate(overrides={"grid.cells": 50, "time.output_count": 7})
    assert run.tau.dtype == np.float64 and run.z.dtype == np.float64
    assert run.tau.shape == (8,) and run.z.shape == (50,)
    for a in (run.x, run.c_a, run.c_b):
        assert a.dtype == np.float64 and a.shape == (8, 50)
    assert set(run.centroids) == {"tau", "z_a", "z_b", "progress"}
    np.testing.assert_array_equal(run.centroids["tau"], run.tau)
    assert isinstance(run.stats["steps"], int) and run.stats == run.summary["stats"]
    assert run.warnings == [] and run.summary["failure"] is None
    assert run.x is run.x, "attributes are made once"


def test_the_conserved_quantity_holds_over_outputs():
    # Dry model: w = 1, so ∫ X dz is conserved (docs/model.md §3), computed here from the arrays.
    run = grainsort.simulate()
    width = 1.0 / run.z.size
    total = run.x.sum(axis=1) * width
    assert np.abs(total - total[0]).max() < 1e-13
    assert np.abs(run.x[-1]).max() > 0.49, "the run sorted"
    # c_A + c_B is the mixture's concentration, the same at every time.
    c = run.c_a + run.c_b
    np.testing.assert_allclose(c, c[0, 0], rtol=1e-14)


def test_the_volume_of_a_is_conserved_when_the_grains_have_one_size():
    # With r_A = r_B, c_A = c (1 + 2X)/2 is linear in X, so ∫ c_A dz is conserved; a mass
    # ratio still drives sorting (K ≠ 0).
    run = grainsort.simulate({"size_ratio": 1.0, "mass_ratio": 1.5})
    amount = run.c_a.sum(axis=1) / run.z.size
    assert np.abs(amount - amount[0]).max() < 1e-13
    assert np.abs(run.c_a[-1] - run.c_a[0]).max() > 0.05, "the run sorted"


def test_profiles_final_keeps_one_row():
    run = grainsort.simulate(overrides={"output.profiles": "final", "grid.cells": 40})
    assert run.x.shape == (1, 40) and run.tau[0] == run.centroids["tau"][-1] == run.summary["tau_end"]
    assert run.centroids["tau"].size >= 21


def test_overrides_are_the_toml_file_form(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text('slope_deg = 20.0\nmodel = "wet"\n[grid]\ncells = 120\n[time]\nend = 3000.0\noutput_count = 12\n')
    from_file = grainsort.simulate(scene)
    overridden = grainsort.simulate(
        overrides={"slope_deg": 20.0, "model": "wet", "grid.cells": 120, "time.end": 3000.0, "time.output_count": 12}
    )
    same_run(from_file, overridden)
    assert from_file.summary["scene"]["domain"] == [0.1, 0.9]
    # A path as str, and overrides on top of a file.
    same_run(grainsort.simulate(str(scene)), from_file)
    other = grainsort.simulate(scene, overrides={"grid.cells": 60})
    assert other.z.size == 60


def test_a_dict_scene_is_the_toml_file_scene():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    table = tomllib.loads(DEFAULT_TOML.read_text())
    assert isinstance(table.get("grid"), dict), "the default scene has nested tables"
    same_run(grainsort.simulate(table), grainsort.simulate(DEFAULT_TOML))
    same_run(grainsort.simulate(None), grainsort.simulate(DEFAULT_TOML))


def test_numpy_values_are_numbers():
    a = grainsort.simulate({"slope_deg": np.float64(22.0), "grid": {"cells": np.int64(30)}})
    b = grainsort.simulate({"slope_deg": 22.0, "grid": {"cells": 30}})
    same_run(a, b)
    outputs = np.linspace(100.0, 1000.0, 4)
    c = grainsort.simulate(overrides={"grid.cells": 30, "time.outputs": outputs, "time.end": 1000.0})
    np.testing.assert_array_equal(c.tau, [0.0, 100.0, 400.0, 700.0, 1000.0])


def test_steady_matches_the_check_values_of_docs_model_section_5():
    # A dry scene with K = −2 exactly, found by bisection on the slope; on 100 uniform cells the
    # centres include 0.005, 0.495 and 0.895, the heights of the table.
    def k_at(slope):
        return grainsort.steady({"slope_deg": slope, "grid": {"cells": 100}}).coefficients["K"]

    lo, hi = 10.0, 40.0
    assert (k_at(lo) + 2) * (k_at(hi) + 2) < 0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (k_at(mid) + 2) * (k_at(lo) + 2) > 0:
            lo = mid
        else:
            hi = mid
    s = grainsort.steady({"slope_deg": 0.5 * (lo + hi), "grid": {"cells": 100}})
    assert s.coefficients["K"] == pytest.approx(-2.0, abs=1e-9)
    assert s.C == pytest.approx(-0.8463499, abs=2e-7)
    for z, x in [(0.005, -0.3432584), (0.495, -0.0808603), (0.895, 0.4434752)]:
        i = int(np.argmin(np.abs(s.z - z)))
        assert s.z[i] == pytest.approx(z, abs=1e-12)
        assert s.x[i] == pytest.approx(x, abs=2e-7)
    # The closed form on every cell, and the interface where it changes sign.
    np.testing.assert_allclose(s.x, 0.5 * np.tanh(s.C - np.log(1 - s.z)), atol=1e-14)
    assert s.interface == pytest.approx(1 - math.exp(s.C), rel=1e-12)


def test_steady_is_what_a_long_run_converges_to():
    s = grainsort.steady(overrides={"grid.cells": 100})
    run = grainsort.simulate(overrides={"grid.cells": 100, "time.end": 1e5, "time.stop_at_steady": 1e-6})
    assert run.stop_reason == "steady-state"
    np.testing.assert_array_equal(s.z, run.z)
    # The run's X∞ uses the discrete C of its grid, steady the continuous one: close, not equal.
    assert np.abs(run.x[-1] - s.x).max() < 0.02
    np.testing.assert_allclose(s.c_a + s.c_b, run.c_a[0] + run.c_b[0], rtol=1e-14)
    assert s.centroids["z_a"] > s.centroids["z_b"], "the larger grains A rise"


def test_steady_has_no_interface_when_nothing_sorts():
    s = grainsort.steady({"size_ratio": 1.0, "mass_ratio": 1.0})
    assert s.coefficients["K"] == 0.0 and s.interface is None
    np.testing.assert_array_equal(s.x, 0.0)


def test_to_pandas_gives_tidy_frames():
    pandas = pytest.importorskip("pandas")
    run = grainsort.simulate(overrides={"grid.cells": 20, "time.output_count": 5})
    frames = run.to_pandas()
    assert isinstance(frames.profiles, pandas.DataFrame)
    assert list(frames.profiles.columns) == ["tau", "z", "x", "c_a", "c_b"]
    assert len(frames.profiles) == 6 * 20
    row = frames.profiles.iloc[3 * 20 + 7]
    assert (row.tau, row.z, row.x, row.c_a) == (run.tau[3], run.z[7], run.x[3, 7], run.c_a[3, 7])
    assert list(frames.centroids.columns) == ["tau", "z_a", "z_b", "progress"]
    np.testing.assert_array_equal(frames.centroids.z_a, run.centroids["z_a"])


def test_to_pandas_without_pandas_says_what_to_install(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas":
            raise ImportError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    run = grainsort.simulate(overrides={"grid.cells": 10})
    with pytest.raises(ImportError, match="pip install pandas"):
        run.to_pandas()


def test_velocity_and_transport_agree_with_each_other_and_the_slip():
    # q_A + q_B = ∫ u' c dz by the cells' midpoint rule, at every output; the slip velocity adds
    # u0' to every u' and to ū (docs/model.md §9).
    run = grainsort.simulate(overrides={"time.output_count": 12})
    assert run.u.shape == run.x.shape
    np.testing.assert_array_equal(run.transport["tau"], run.tau)
    dz = np.diff(run.z).mean()
    flux = (run.u * (run.c_a + run.c_b)).sum(axis=1) * dz
    np.testing.assert_allclose(flux, run.transport["q_a"] + run.transport["q_b"], rtol=1e-12)
    assert np.all(np.diff(run.transport["distance"]) > 0)
    assert run.transport["distance"][-1] == run.summary["transport"]["distance"]
    # At τ = 0 the state is the same in both runs, so the shift is exact there.
    slipping = grainsort.simulate(overrides={"time.output_count": 12, "slip_velocity": 0.75})
    np.testing.assert_allclose(slipping.u[0] - run.u[0], 0.75, rtol=1e-12)
    np.testing.assert_allclose(slipping.transport["mean_velocity"] - run.transport["mean_velocity"], 0.75, rtol=1e-6)


def test_grains_give_seconds_and_metres():
    # docs/model.md §10's check values: these grains give r_A/r_B = 1.2, h/r_AB = 10 and the
    # time scale √(r_AB/g) = 0.0236781 s.
    grains = {"diameter_a": 0.006, "diameter_b": 0.005, "density_a": 2650.0, "density_b": 2500.0, "depth": 0.055}
    run = grainsort.simulate({"grains": grains, "grid": {"cells": 40}})
    scale = run.summary["time_scale_seconds"]
    assert scale == pytest.approx(0.0236781, rel=1e-5)
    np.testing.assert_allclose(run.t, run.tau * scale, rtol=1e-15)
    np.testing.assert_allclose(run.centroids["t"], run.centroids["tau"] * scale, rtol=1e-15)
    np.testing.assert_allclose(run.y, run.z * 0.055, rtol=1e-15)
    # The ratios the grains give stand beside the scene, which leaves them out as a scene file does.
    assert run.summary["ratios"]["size_ratio"] == pytest.approx(1.2, rel=1e-12)
    assert "size_ratio" not in run.summary["scene"]
    plain = grainsort.simulate(overrides={"grid.cells": 40})
    assert plain.t is None and plain.y is None and "t" not in plain.centroids


def test_verify_estimates_the_error_against_a_finer_run():
    # The estimate of t_0.5 on 40 cells brackets its true error, taken against 640 cells at a
    # tight tolerance (the library's own bracketing check is tests/verify.rs).
    base = {"grid": {"cells": 40}}
    run = grainsort.simulate(base, verify=True)
    estimate = run.summary["error_estimate"]
    t50 = estimate["t_progress"]["0.5"]
    assert t50["total"] == pytest.approx(t50["spatial"] + t50["temporal"])
    fine = grainsort.simulate(
        {"grid": {"cells": 640}, "solver": {"rtol": 1e-11, "atol": 1e-14}, "time": {"end": run.summary["tau_end"]}}
    )
    true = run.t_progress[0.5] - fine.t_progress[0.5]
    assert 1 / 3 <= abs(t50["total"]) / abs(true) <= 3, (t50, true)
    assert "error_estimate" not in grainsort.simulate(base).summary


def test_accuracy_refines_until_reached_or_raises():
    run = grainsort.simulate({"accuracy": 1e-3, "grid": {"cells": 20}})
    accuracy = run.summary["accuracy"]
    assert accuracy["achieved"]["total"] <= 1e-3 and accuracy["cells"] == run.z.size
    with pytest.raises(grainsort.SceneError, match="accuracy"):
        grainsort.simulate({"accuracy": 2.0})


def test_a_downstream_run_is_in_distance():
    scene = {"evolution": "downstream", "grid": {"cells": 40}}
    run = grainsort.simulate(scene)
    assert run.evolution == "downstream" and run.stop_reason == "steady-state"
    np.testing.assert_array_equal(run.distance, run.tau)
    assert run.l_progress == run.t_progress and run.distance_m is None
    assert run.summary["l_progress"]["0.5"] == run.l_progress[0.5]
    assert run.summary["distance_end"] == run.distance[-1] and "tau_end" not in run.summary
    assert "distance" in run.centroids and "tau" not in run.transport
    assert grainsort.simulate({**scene, "evolution": "time"}).distance is None
    grains = {"diameter_a": 0.006, "diameter_b": 0.005, "density_a": 2650.0, "density_b": 2500.0, "depth": 0.055}
    metres = grainsort.simulate({**scene, "grains": grains})
    np.testing.assert_allclose(metres.distance_m, metres.distance * 0.0055, rtol=1e-12)
    assert metres.summary["l_progress_m"]["0.5"] == pytest.approx(metres.l_progress[0.5] * 0.0055, rel=1e-12)
