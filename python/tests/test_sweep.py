"""grainsort.sweep: the records of results.jsonl, in product order, the same as single runs."""

import concurrent.futures
import json
import os
import subprocess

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
    base = {"grid": {"cells": 40}, "solver": {"max_steps": 20}}
    records = grainsort.sweep({"base": base, "axes": {"slope_deg": [25.0]}})
    (r,) = records
    assert r["status"] == "solver-failure" and r["stop_reason"] == "solver-failure"
    # Typed, as the failure of summary.json and of SolverError.
    with pytest.raises(grainsort.SolverError) as e:
        grainsort.simulate({**base, "slope_deg": 25.0})
    assert r["failure"] == e.value.run.summary["failure"]
    assert (r["failure"]["kind"], r["failure"]["flag"], r["failure"]["code"]) == ("step-budget", "CV_TOO_MUCH_WORK", -1)
    assert (r["failure"]["tau"], r["failure"]["step"]) == (e.value.tau, e.value.step) and r["tau_end"] == e.value.tau


def test_a_scene_refused_when_it_runs_is_a_typed_record():
    # The first scene and the last value of each axis are validated before the first scene;
    # the others when their turn comes.
    records = grainsort.sweep({"base": {"grid": {"cells": 20}, "time": {"end": 50.0}},
                               "axes": {"slope_deg": [20.0, 95.0, 25.0]}})
    assert [r["status"] for r in records] == ["ok", "invalid-scene", "ok"]
    failure = records[1]["failure"]
    assert (failure["kind"], failure["flag"], failure["code"], failure["tau"]) == ("invalid-scene", "INVALID_SCENE", None, None)
    assert "`slope_deg` = 95.0" in failure["message"] and records[1]["parameters"] == {"slope_deg": 95.0}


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


@pytest.mark.parametrize("jobs", [0, -1, 4097, 2**70, 10**5000], ids=["0", "-1", "4097", "2**70", "10**5000"])
def test_jobs_is_one_to_4096_threads(jobs):
    # The command line's --jobs rule; -1 and 2**70 gave OverflowError.
    with pytest.raises(ValueError, match=r"^jobs = .* is out of range: give a number of threads in \[1, 4096\]") as e:
        grainsort.sweep(SWEEP, jobs=jobs)
    assert "\n" not in str(e.value) and type(e.value) is ValueError
    with pytest.raises(TypeError, match="jobs must be an int or None"):
        grainsort.sweep(SWEEP, jobs=2.0)


def test_a_huge_sweep_is_refused_before_anything_is_made():
    huge = {"axes": {"slope_deg": {"from": 20.0, "to": 30.0, "count": 1000000},
                     "alpha": {"from": 0.5, "to": 2.0, "count": 1000000}}}
    with pytest.raises(grainsort.SceneError, match=r"slope_deg \(1000000\) × alpha \(1000000\) give 1000000000000 scenes"):
        grainsort.sweep(huge)


def test_a_sweep_returned_in_memory_has_at_most_a_million_scenes():
    # Four million records would be about 18 GB of dicts, made after hours of work.
    big = {"axes": {"slope_deg": {"from": 20.0, "to": 30.0, "count": 2000},
                    "alpha": {"from": 0.5, "to": 2.0, "count": 2000}}}
    with pytest.raises(grainsort.SceneError, match=r"^sweep axes slope_deg \(2000\) × alpha \(2000\) give 4000000 scenes, "
                       r"more than the 1000000 grainsort.sweep returns in memory"):
        grainsort.sweep(big)


def test_a_repeated_scene_is_refused_naming_both():
    with pytest.raises(grainsort.SceneError, match=r"slope_deg = 20: .*the same scene as scene 0 \(slope_deg = 20.0\)"):
        grainsort.sweep({"axes": {"slope_deg": [20.0, 25.0, 20]}})


SMALL = {"base": {"grid": {"cells": 30}, "time": {"end": 50.0}}, "axes": {"slope_deg": [24.0, 26.0]}}


def test_a_sweep_into_a_directory_resumes_and_returns_every_record(tmp_path):
    first = grainsort.sweep(SMALL, out=tmp_path)
    lines = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert sorted(lines, key=lambda r: r["index"]) == first
    assert all((tmp_path / r["run_dir"] / "summary.json").is_file() for r in first)
    # In memory, the same records but for where the files are.
    assert [{**strip(r), "run_dir": None} for r in first] == [strip(r) for r in grainsort.sweep(SMALL)]
    # Nothing left to run: the same records, finished when they first did.
    assert grainsort.sweep(SMALL, out=tmp_path) == first
    # A wider sweep runs only its new scene, and returns its own records, not the stranger's.
    wider = {**SMALL, "axes": {"slope_deg": [26.0, 28.0]}}
    records = grainsort.sweep(wider, out=str(tmp_path))
    assert [r["parameters"]["slope_deg"] for r in records] == [26.0, 28.0]
    assert records[0] == first[1]
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 3


def test_failed_scenes_of_a_directory_run_again_only_when_asked(tmp_path):
    failing = {"base": {"grid": {"cells": 40}, "solver": {"max_steps": 20}}, "axes": {"slope_deg": [25.0]}}
    (before,) = grainsort.sweep(failing, out=tmp_path)
    assert before["status"] == "solver-failure"
    assert grainsort.sweep(failing, out=tmp_path) == [before]
    (again,) = grainsort.sweep(failing, out=tmp_path, retry_failed=True)
    assert again["status"] == "solver-failure" and again["finished"] > before["finished"]
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 1


def test_a_damaged_directory_is_an_os_error_naming_the_line(tmp_path):
    (tmp_path / "results.jsonl").write_text("{not a record}\n")
    with pytest.raises(OSError, match=r"results.jsonl line 1: not a record"):
        grainsort.sweep(SMALL, out=tmp_path)


def test_an_unusable_out_is_an_os_error_in_one_bounded_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OSError, match="cannot use out: an empty path names no directory"):
        grainsort.sweep(SMALL, out="")
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "file").write_text("")
    with pytest.raises(OSError, match="cannot use out: file: File exists"):
        grainsort.sweep(SMALL, out="file")
    with pytest.raises(OSError) as e:
        grainsort.sweep(SMALL, out="x" * 5000)
    assert len(str(e.value)) < 400 and "more characters" in str(e.value)


def test_out_and_retry_failed_need_each_other_and_no_executor(tmp_path):
    with pytest.raises(ValueError, match="give out= too"):
        grainsort.sweep(SMALL, retry_failed=True)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        with pytest.raises(ValueError, match="leave executor out"):
            grainsort.sweep(SMALL, out=tmp_path, executor=pool)


@pytest.mark.skipif("GRAINSORT" not in os.environ, reason="GRAINSORT names no command-line binary")
def test_python_and_the_command_line_resume_each_other(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text("[base]\ngrid.cells = 30\ntime.end = 50.0\n[axes]\nslope_deg = [24.0, 26.0, 28.0]\n")
    out = tmp_path / "out"
    head = tmp_path / "head.toml"
    head.write_text("[base]\ngrid.cells = 30\ntime.end = 50.0\n[axes]\nslope_deg = [24.0, 26.0]\n")
    grainsort.sweep(head, out=out)
    ran = subprocess.run([os.environ["GRAINSORT"], "sweep", str(path), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert ran.returncode == 0, ran.stderr
    assert "2 already done, 1 to run" in ran.stderr + ran.stdout
    lines = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert grainsort.sweep(path, out=out) == sorted(lines, key=lambda r: r["index"])
