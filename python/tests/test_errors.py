"""Errors: SceneError (a ValueError) naming the field, SolverError (a RuntimeError) with the
partial run, and panics as RuntimeError."""

import numpy as np
import pytest

import grainsort


@pytest.mark.parametrize(
    "scene, overrides, names",
    [
        ({"restitution": 2.0}, None, ["`restitution`", "(0, 1)"]),
        ({"slope": 20.0}, None, ["unknown field `slope`"]),
        ({"grid": {"cells": 1}}, None, ["`grid.cells`"]),
        ({"grid": {"cells": 1.5}}, None, ["`grid.cells`"]),
        (None, {"time.end": -1.0}, ["`time.end`"]),
        (None, {"solver.method": "rk45"}, ["`solver.method`", "bdf-band"]),
        (None, {"model.x": 1}, ["model.x=1", "`model` is not a table"]),
        ({"grid": {"cells": None}}, None, ["`grid.cells`", "NoneType"]),
        ({"grid": {"cells": {1, 2}}}, None, ["`grid.cells`", "set"]),
        ({1: 2}, None, ["keys are str"]),
    ],
)
def test_a_refused_scene_names_its_field(scene, overrides, names):
    with pytest.raises(grainsort.SceneError) as e:
        grainsort.simulate(scene, overrides=overrides)
    message = str(e.value)
    for name in names:
        assert name in message
    assert "\n" not in message
    assert isinstance(e.value, ValueError)
    # steady refuses the same scenes with the same message, but for values of the times and the
    # solver out of range, which it does not use (a scene it cannot read is refused all the same).
    if "out of range" in message and ("`time." in message or "`solver." in message):
        grainsort.steady(scene, overrides=overrides)
        return
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        grainsort.steady(scene, overrides=overrides)


def test_steady_is_not_refused_for_what_only_a_run_holds():
    with pytest.raises(grainsort.SceneError, match="output times"):
        grainsort.simulate(overrides={"grid.cells": 200000})
    assert len(grainsort.steady(overrides={"grid.cells": 200000}).x) == 200000


def test_bad_toml_and_missing_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("slope_deg = = 3")
    with pytest.raises(grainsort.SceneError, match="not valid TOML"):
        grainsort.simulate(bad)
    with pytest.raises(FileNotFoundError, match="missing.toml"):
        grainsort.simulate(tmp_path / "missing.toml")
    with pytest.raises(grainsort.SceneError, match="expected a dict or the path"):
        grainsort.simulate(3)


def test_a_solver_failure_carries_the_partial_run():
    with pytest.raises(grainsort.SolverError) as e:
        grainsort.simulate(overrides={"solver.max_steps": 5, "grid.cells": 50})
    err = e.value
    assert isinstance(err, RuntimeError)
    assert (err.flag, err.kind, err.code) == ("CV_TOO_MUCH_WORK", "step-budget", -1)
    assert err.tau > 0 and err.step > 0
    assert "CV_TOO_MUCH_WORK" in str(err) and "τ =" in str(err)
    run = err.run
    assert run.stop_reason == "solver-failure"
    assert run.tau[-1] == err.tau and run.x.shape == (run.tau.size, 50)
    assert run.stats["steps"] == 5
    assert run.summary["failure"]["flag"] == "CV_TOO_MUCH_WORK" and run.summary["failure"]["tau"] == err.tau


def test_a_wall_budget_is_a_solver_error_too():
    with pytest.raises(RuntimeError) as e:
        grainsort.simulate(overrides={"slope_deg": 12.0, "grid.cells": 2000, "time.end": 1e9, "solver.max_seconds": 0.05})
    assert e.value.flag == "WALL_BUDGET_EXCEEDED" and e.value.code is None
    assert e.value.run.tau[-1] == e.value.tau


def test_a_panic_arrives_as_runtime_error():
    with pytest.raises(RuntimeError, match="grainsort panicked: on purpose"):
        grainsort._grainsort._panic_in_solver_thread("on purpose")
    # The module still works afterwards.
    assert grainsort.simulate(overrides={"grid.cells": 10}).z.size == 10


SMALL = {"grid": {"cells": 20}, "time": {"end": 200.0}}


def budget(scene, verify):
    """The most steps a run of `scene` and (with `verify`) each of its comparison runs take."""
    run = grainsort.simulate(scene, verify=verify)
    runs = run.summary["error_estimate"]["runs"] if verify else []
    return max([run.stats["steps"]] + [r["steps"] for r in runs])


def test_a_failed_estimate_keeps_the_completed_run():
    # A step budget the run fits in and its comparison on 2N cells does not.
    steps = budget(SMALL, verify=False)
    scene = {**SMALL, "solver": {"max_steps": steps}}
    with pytest.raises(grainsort.EstimateError) as e:
        grainsort.simulate(scene, verify=True)
    err = e.value
    assert isinstance(err, RuntimeError) and not isinstance(err, grainsort.SolverError)
    assert "error estimate failed" in str(err) and "\n" not in str(err)
    # The user's run, complete and the same as without verify.
    plain = grainsort.simulate(scene)
    assert err.run.stop_reason == "end-time" and err.run.tau[-1] == 200.0
    np.testing.assert_array_equal(err.run.x, plain.x)
    assert "error_estimate" not in err.run.summary
    # The comparison run's failure, typed, and that run up to it.
    assert (err.flag, err.kind, err.code) == ("CV_TOO_MUCH_WORK", "step-budget", -1)
    assert err.rerun.stop_reason == "solver-failure" and err.rerun.tau[-1] == err.tau < 200.0
    assert err.step > 0 and err.rerun.summary["failure"]["flag"] == err.flag
    assert err.rerun.summary["scene"]["solver"]["rtol"] == pytest.approx(1e-6) and err.rerun.z.size == 40
    # The first run of an accuracy refinement the same.
    with pytest.raises(grainsort.EstimateError) as e:
        grainsort.simulate({**scene, "accuracy": 1e-4})
    np.testing.assert_array_equal(e.value.run.x, plain.x)


def test_a_refinement_that_fails_later_keeps_its_last_estimated_run():
    # At 30° the estimates run 2N. Enough steps for the first run, its estimate and the next
    # round's run, not for all of that run's comparison runs.
    steep = {**SMALL, "slope_deg": 30.0}
    n1 = grainsort.simulate({**steep, "accuracy": 1e-4}).summary["accuracy"]["steps"][1]["cells"]
    steps = max(budget(steep, verify=True), budget({**steep, "grid": {"cells": n1}}, verify=False))
    with pytest.raises(grainsort.AccuracyError) as e:
        grainsort.simulate({**steep, "accuracy": 1e-4, "solver": {"max_steps": steps}})
    err = e.value
    assert str(err).startswith("accuracy 1e-4 not reached: estimated relative error")
    assert "the estimate failed: the comparison run on" in str(err)
    assert ".run is the last run whose estimate completed (N = 20, rtol 1e-6)" in str(err)
    assert err.run.z.size == 20 and err.run.summary["error_estimate"]["z_a"]["total"] != 0.0
    # What was tried: the refined N too, whose estimate failed.
    assert [s["cells"] for s in err.run.summary["accuracy"]["steps"]] == [20, n1]
    cause = err.cause
    assert cause is err.__cause__ and isinstance(cause, grainsort.EstimateError)
    assert cause.run.z.size == n1 and cause.run.stop_reason == "end-time"
    assert cause.rerun.stop_reason == "solver-failure" and cause.flag == "CV_TOO_MUCH_WORK"
    # The refinement's limits: no cause. Its next round, 25 705 cells, holds too many profiles.
    many = {**SMALL, "time": {"end": 200.0, "output_count": 10000}, "solver": {"rtol": 1e-9, "atol": 1e-12}}
    with pytest.raises(grainsort.AccuracyError) as e:
        grainsort.simulate({**many, "accuracy": 1e-9})
    assert e.value.cause is None and "the refined scene is refused: scene field `grid.cells`" in str(e.value)
