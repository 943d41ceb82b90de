"""Results and exceptions pickle with their attributes, so multiprocessing can return and raise them."""

import concurrent.futures
import multiprocessing
import pickle

import numpy as np
import pytest

import grainsort

SMALL = {"grid": {"cells": 20}, "time": {"end": 200.0}}


def equal(x, y, where):
    """x and y hold the same values, arrays (NaN equal to NaN) and dicts of them included."""
    assert type(x) is type(y), where
    if isinstance(x, np.ndarray):
        np.testing.assert_array_equal(x, y, err_msg=where)
    elif isinstance(x, dict):
        assert list(x) == list(y), where
        for k in x:
            equal(x[k], y[k], f"{where}[{k!r}]")
    elif isinstance(x, (grainsort.Run, grainsort.Steady, grainsort.Sensitivity)):
        same(x, y)
    else:
        assert x == y, where


def same(a, b):
    """Two results (Run, Steady, Sensitivity) hold equal attributes."""
    assert type(a) is type(b)
    names = [n for n in dir(a) if not n.startswith("_") and n != "to_pandas"]
    assert names
    for name in names:
        equal(getattr(a, name), getattr(b, name), name)


def round_trip(value):
    return pickle.loads(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))


def test_results_pickle_with_their_attributes():
    run = grainsort.simulate(SMALL, verify=True)
    same(run, round_trip(run))
    assert round_trip(run).summary["error_estimate"] == run.summary["error_estimate"]
    grains = grainsort.simulate({**SMALL, "grains": {"diameter_a": 0.006, "diameter_b": 0.005, "density_a": 2650.0,
                                                     "density_b": 2500.0, "depth": 0.055}})
    assert grains.t is not None and grains.y is not None
    same(grains, round_trip(grains))
    steady = grainsort.steady({"slope_deg": 20})
    same(steady, round_trip(steady))
    sens = grainsort.sensitivity(SMALL, params=["slope_deg", "size_ratio"])
    back = round_trip(sens)
    same(sens, back)
    assert repr(back) == repr(sens) and repr(back.run) == repr(sens.run)


def solver_error():
    try:
        grainsort.simulate({**SMALL, "solver": {"max_steps": 5}})
    except grainsort.SolverError as e:
        return e
    raise AssertionError("no SolverError")


def test_every_exception_pickles_with_its_attributes():
    e = solver_error()
    back = round_trip(e)
    assert type(back) is grainsort.SolverError and str(back) == str(e)
    for name in ("flag", "kind", "code", "tau", "step", "message"):
        assert getattr(back, name) == getattr(e, name), name
    same(back.run, e.run)

    with pytest.raises(grainsort.SceneError) as scene:
        grainsort.simulate({"slope": 1.0})
    assert str(round_trip(scene.value)) == str(scene.value)

    steps = grainsort.simulate(SMALL).stats["steps"]
    with pytest.raises(grainsort.EstimateError) as estimate:
        grainsort.simulate({**SMALL, "solver": {"max_steps": steps}}, verify=True)
    back = round_trip(estimate.value)
    assert (back.flag, back.tau) == (estimate.value.flag, estimate.value.tau)
    same(back.run, estimate.value.run)
    same(back.rerun, estimate.value.rerun)

    with pytest.raises(grainsort.AccuracyError) as accuracy:
        # Its next round, 25 705 cells, would hold too many profiles.
        many = {"grid": {"cells": 20}, "time": {"end": 200.0, "output_count": 10000}}
        grainsort.simulate({**many, "accuracy": 1e-9, "solver": {"rtol": 1e-9, "atol": 1e-12}})
    back = round_trip(accuracy.value)
    assert back.cause is None and str(back) == str(accuracy.value)
    same(back.run, accuracy.value.run)


def run_in_child(cells):
    return grainsort.simulate({**SMALL, "grid": {"cells": cells}})


def fail_in_child(steps):
    grainsort.simulate({**SMALL, "solver": {"max_steps": steps}})


@pytest.mark.parametrize("method", ["fork", "spawn", "forkserver"])
def test_a_process_pool_returns_runs_and_raises_solver_errors(method):
    # The parent has used grainsort first: a forked child must not wait on the parent's solver thread.
    here = run_in_child(30)
    pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context(method))
    try:
        there = pool.submit(run_in_child, 30).result(timeout=60)
        with pytest.raises(grainsort.SolverError) as e:
            pool.submit(fail_in_child, 5).result(timeout=60)
    except BaseException:
        # A child that hangs (as a forked one did, waiting on the parent's solver thread) fails
        # the test instead of holding pytest at the pool's shutdown.
        for process in list(getattr(pool, "_processes", {}).values()):
            process.kill()
        raise
    finally:
        pool.shutdown(cancel_futures=True)
    # The same numbers; only the wall time differs between two runs.
    here.summary["wall_seconds"] = there.summary["wall_seconds"]
    same(there, here)
    assert e.value.flag == "CV_TOO_MUCH_WORK" and e.value.run.stats["steps"] == 5
    assert e.value.run.tau[-1] == e.value.tau
