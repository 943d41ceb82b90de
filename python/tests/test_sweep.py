"""grainsort.sweep: the records of results.jsonl, in product order, the same as single runs."""

import pytest

import grainsort

SWEEP = {
    "base": {"grid": {"cells": 60}, "time": {"end": 1e5, "stop_at_progress": 0.99}},
    "axes": {"slope_deg": [22.0, 26.0], "size_ratio": {"from": 1.1, "to": 1.3, "count": 3}},
}


def strip(record):
    """A record without what differs between two runs of one scene: when and how fast it ran."""
    return {k: v for k, v in record.items() if k not in ("wall_seconds", "finished")}


def test_records_are_the_single_runs_in_product_order():
    records = grainsort.sweep(SWEEP, jobs=2)
    assert [r["index"] for r in records] == list(range(6))
    assert [r["parameters"]["slope_deg"] for r in records] == [22.0] * 3 + [26.0] * 3
    for r in records:
        assert r["status"] == "ok" and r["stop_reason"] == "progress" and r["failure"] is None
        run = grainsort.simulate(SWEEP["base"], overrides=r["parameters"])
        assert r["t_progress"]["0.99"] == run.t_progress[0.99]
        assert r["final_centroids"]["z_a"] == run.centroids["z_a"][-1]
        assert r["stats"] == run.stats
    assert len({r["key"] for r in records}) == 6
    # Threads change nothing but the wall time.
    assert [strip(r) for r in grainsort.sweep(SWEEP, jobs=1)] == [strip(r) for r in records]


def test_a_sweep_file_is_the_dict(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(
        "[base]\n[base.grid]\ncells = 60\n[base.time]\nend = 1e5\nstop_at_progress = 0.99\n"
        '[axes]\nslope_deg = [22.0, 26.0]\nsize_ratio = { from = 1.1, to = 1.3, count = 3 }\n'
    )
    assert [strip(r) for r in grainsort.sweep(path)] == [strip(r) for r in grainsort.sweep(SWEEP)]


def test_overrides_apply_to_the_base():
    records = grainsort.sweep(SWEEP, overrides={"grid.cells": 30, "slope_deg": 99.0, "time.stop_at_progress": 0.9})
    # slope_deg is an axis, so it still varies; the rest holds for every scene.
    assert all(r["stop_reason"] == "progress" and "0.99" not in r["t_progress"] for r in records)
    run = grainsort.simulate({"grid": {"cells": 30}, "slope_deg": 26.0, "size_ratio": 1.3,
                              "time": {"end": 1e5, "stop_at_progress": 0.9}})
    assert records[-1]["t_progress"]["0.9"] == run.t_progress[0.9]


def test_a_failing_scene_is_a_record_not_an_exception():
    records = grainsort.sweep({"base": {"grid": {"cells": 40}, "solver": {"max_steps": 20}},
                               "axes": {"slope_deg": [25.0]}})
    (r,) = records
    assert r["status"] == "solver-failure" and r["stop_reason"] is None
    # Typed, as the failure of summary.json and of SolverError.
    with pytest.raises(grainsort.SolverError) as e:
        grainsort.simulate({"grid": {"cells": 40}, "solver": {"max_steps": 20}, "slope_deg": 25.0})
    assert r["failure"] == e.value.run.summary["failure"]
    assert (r["failure"]["kind"], r["failure"]["flag"], r["failure"]["code"]) == ("step-budget", "CV_TOO_MUCH_WORK", -1)
    assert (r["failure"]["tau"], r["failure"]["step"]) == (e.value.tau, e.value.step) and r["tau_end"] == e.value.tau


@pytest.mark.parametrize(
    "sweep, names",
    [
        ({"axes": {"slope_deg": []}}, ["`slope_deg`", "empty"]),
        ({"axes": {"slope_deg": [20.0, 95.0]}}, ["slope_deg = 95.0", "(0, 90)"]),
        ({"base": {"slope_deg": 20.0}}, ["`axes`", "missing"]),
        ({"axis": {"slope_deg": [20.0]}}, ["`axis`", "unknown"]),
    ],
)
def test_a_bad_sweep_names_its_axis(sweep, names):
    with pytest.raises(grainsort.SceneError) as e:
        grainsort.sweep(sweep)
    for name in names:
        assert name in str(e.value)


def test_jobs_must_be_positive():
    with pytest.raises(ValueError, match="jobs"):
        grainsort.sweep(SWEEP, jobs=0)
