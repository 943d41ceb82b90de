"""grainsort.sensitivity: the forward sensitivities against central finite differences of two
grainsort.simulate runs, the shapes and keys of sensitivity.json, and its refusals."""

import numpy as np
import pytest

import grainsort

# N = 60, τ to 3000 (past 99 % at 25°), tight tolerances so that the differences resolve.
SCENE = {
    "grid": {"cells": 60},
    "time": {"end": 3000.0, "output_count": 30},
    "solver": {"rtol": 1e-10, "atol": 1e-13},
}
PARAMS = ["slope_deg", "size_ratio", "mean_x"]


def quantities(run):
    """The results compared: t_0.5, t_0.95, the final centroids and separation, every X."""
    z_a, z_b = run.centroids["z_a"][-1], run.centroids["z_b"][-1]
    return {
        "t_0.5": run.t_progress[0.5],
        "t_0.95": run.t_progress[0.95],
        "final z_a": z_a,
        "final z_b": z_b,
        "final separation": z_a - z_b,
        "z_a": run.centroids["z_a"],
        "x": run.x,
    }


@pytest.fixture(scope="module")
def sens():
    return grainsort.sensitivity(SCENE, params=PARAMS)


def test_shapes_follow_params_tau_and_z(sens):
    n = len(PARAMS)
    assert sens.params == PARAMS
    assert sens.values.shape == (n,) and sens.values[0] == 25.0 and sens.values[2] == 0.0
    assert sens.tau.shape == (31,) and sens.z.shape == (60,)
    np.testing.assert_array_equal(sens.tau, sens.run.tau)
    np.testing.assert_array_equal(sens.z, sens.run.z)
    assert sens.dx.dtype == np.float64 and sens.dx.shape == (n, 31, 60)
    assert sens.dz_a.shape == (31, n) and sens.dz_b.shape == (31, n) and sens.dprogress.shape == (31, n)
    # sensitivity.json's shape: {level: {param: {derivative, elasticity}}}, levels as Run.t_progress has them.
    assert sorted(sens.t_progress) == sorted(sens.run.t_progress) == [0.5, 0.9, 0.95, 0.99]
    for d in [*sens.t_progress.values(), *sens.final_centroids.values(), sens.final_separation]:
        assert list(d) == PARAMS
        assert all(set(e) == {"derivative", "elasticity"} for e in d.values())
    assert set(sens.final_centroids) == {"z_a", "z_b"}
    # θ = 0 (mean_x): a relative change is undefined.
    assert sens.final_separation["mean_x"]["elasticity"] is None
    # The elasticity is θ/Q · dQ/dθ.
    e = sens.t_progress[0.95]["slope_deg"]
    assert e["elasticity"] == pytest.approx(25.0 / sens.run.t_progress[0.95] * e["derivative"], rel=1e-12)


def test_sensitivities_match_central_finite_differences_of_two_runs(sens):
    base = quantities(sens.run)
    for j, (param, value) in enumerate(zip(PARAMS, sens.values)):
        h = 1e-5 * abs(value) if value != 0.0 else 1e-5
        plus = quantities(grainsort.simulate(SCENE, overrides={param: value + h}))
        minus = quantities(grainsort.simulate(SCENE, overrides={param: value - h}))
        fd = {k: (np.asarray(plus[k]) - np.asarray(minus[k])) / (2.0 * h) for k in base}
        ours = {
            "t_0.5": sens.t_progress[0.5][param]["derivative"],
            "t_0.95": sens.t_progress[0.95][param]["derivative"],
            "final z_a": sens.final_centroids["z_a"][param]["derivative"],
            "final z_b": sens.final_centroids["z_b"][param]["derivative"],
            "final separation": sens.final_separation[param]["derivative"],
            "z_a": sens.dz_a[:, j],
            "x": sens.dx[j],
        }
        for k in base:
            d, f = np.asarray(ours[k]), fd[k]
            # Relative to the largest derivative of the quantity, with a floor of an elasticity of
            # 1e-5: below it the difference quotient is the solver's round-off over the step.
            floor = 1e-5 * np.abs(base[k]).max() / (abs(value) if value != 0.0 else 1.0)
            err = np.abs(d - f).max() / (max(np.abs(f).max(), np.abs(d).max()) + floor)
            assert err < 1e-3, f"{param}, {k}: sensitivity {d} vs finite difference {f}"
            assert np.abs(f).max() > 0 or k.startswith("final"), f"{param}, {k}: the runs did not move"


def test_unknown_parameters_and_methods_without_sensitivities_are_refused():
    with pytest.raises(grainsort.SceneError, match="unknown parameter `slope`: allowed .*slope_deg"):
        grainsort.sensitivity(params=["slope"])
    with pytest.raises(grainsort.SceneError, match="params is empty"):
        grainsort.sensitivity(params=[])
    with pytest.raises(grainsort.SceneError, match="solver.method"):
        grainsort.sensitivity(overrides={"solver.method": "erk"}, params=["slope_deg"])
    with pytest.raises(TypeError):
        grainsort.sensitivity({"slope_deg": 20})  # params is required
    for bad, says in [(3, "params: expected a str or a list of str"), ([3], "params: expected a str"),
                      (["slope_deg"] * 100, "params lists 100 items: at most")]:
        with pytest.raises(grainsort.SceneError, match=says):
            grainsort.sensitivity(params=bad)


def test_one_parameter_may_be_given_as_a_str():
    scene = {"grid": {"cells": 20}, "time": {"end": 50.0}}
    one = grainsort.sensitivity(scene, params="alpha")
    assert one.params == ["alpha"]
    np.testing.assert_array_equal(one.dx, grainsort.sensitivity(scene, params=["alpha"]).dx)


def test_a_downstream_run_has_the_sensitivities_of_its_sorting_lengths():
    scene = {"evolution": "downstream", "grid": {"cells": 40}, "slip_velocity": 1.0}
    sens = grainsort.sensitivity(scene, params=["slip_velocity", "alpha"])
    assert sens.run.evolution == "downstream" and set(sens.t_progress) == set(sens.run.l_progress)
    # Faster grains carry the mixture further before it sorts.
    assert sens.t_progress[0.5]["slip_velocity"]["derivative"] > 0.0
    h = 1e-4
    up = grainsort.simulate({**scene, "slip_velocity": 1.0 + h}).l_progress[0.5]
    down = grainsort.simulate({**scene, "slip_velocity": 1.0 - h}).l_progress[0.5]
    assert sens.t_progress[0.5]["slip_velocity"]["derivative"] == pytest.approx((up - down) / (2 * h), rel=1e-4)
