"""grainsort.sweep on the caller's concurrent.futures.Executor: the records of jobs=N, in product
order, with progress, cancellation and refusals."""

import concurrent.futures
import multiprocessing
import os
import signal
import subprocess
import sys
import threading

import pytest

import grainsort

SWEEP = {
    "base": {"grid": {"cells": 60}, "time": {"end": 1e5, "stop_at_progress": 0.99}},
    "axes": {"slope_deg": [22.0, 26.0], "size_ratio": {"from": 1.1, "to": 1.3, "count": 3}},
}


def strip(record):
    """A record without what differs between two runs of one scene: when and how fast it ran."""
    return {k: v for k, v in record.items() if k not in ("wall_seconds", "finished")}


@pytest.fixture(scope="module")
def threads():
    return [strip(r) for r in grainsort.sweep(SWEEP, jobs=2)]


@pytest.mark.parametrize("start", ["fork", "spawn"])
@pytest.mark.parametrize("chunksize", [None, 1, 4, 100])
def test_a_process_pool_gives_the_records_of_threads(threads, start, chunksize):
    # The parent has solved before it forks (the fixture): a forked worker must start its own
    # solver thread rather than wait for the parent's.
    context = multiprocessing.get_context(start)
    seen = []
    with concurrent.futures.ProcessPoolExecutor(2, mp_context=context) as pool:
        records = grainsort.sweep(SWEEP, executor=pool, chunksize=chunksize, progress=lambda *a: seen.append(a))
    assert [strip(r) for r in records] == threads
    tasks = 6 if chunksize is None else -(-6 // chunksize)
    assert seen[0] == (0, 6) and seen[-1] == (6, 6) and len(seen) == 1 + tasks
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


FORKED = """
import concurrent.futures, multiprocessing, grainsort
def steps():
    return grainsort.simulate(overrides={"grid.cells": 20}).stats["steps"]
here = steps()  # this thread's solver thread exists now, and the child inherits its queue
with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
    assert pool.submit(steps).result() == here
print("ok")
"""


def test_a_simulation_in_a_forked_child_runs():
    # In a child process of its own session: a forked worker that waited for its parent's solver
    # thread would hang, and is killed with its parent.
    child = subprocess.Popen([sys.executable, "-c", FORKED], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, start_new_session=True)
    try:
        out, err = child.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
        raise AssertionError("a forked worker hung") from None
    assert child.returncode == 0 and out == "ok\n", err


def test_a_thread_pool_works_too(threads):
    # The chunks release the GIL, so threads run them in parallel; a NumPy integer is a chunk size.
    numpy = pytest.importorskip("numpy")
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        assert [strip(r) for r in grainsort.sweep(SWEEP, executor=pool, chunksize=numpy.int64(2))] == threads


def test_overrides_and_failures_are_those_of_threads():
    sweep = {"base": {"grid": {"cells": 40}}, "axes": {"solver.max_steps": [20, 100000]}}
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        records = grainsort.sweep(sweep, executor=pool, overrides={"time.end": 500.0})
    assert [strip(r) for r in records] == [strip(r) for r in grainsort.sweep(sweep, overrides={"time.end": 500.0})]
    assert [r["status"] for r in records] == ["solver-failure", "ok"]


class Refusing(concurrent.futures.Executor):
    """Runs the first `n` tasks it is given at once, then fails one; counts what it was asked."""

    def __init__(self, n):
        self.n, self.submitted, self.futures = n, 0, []

    def submit(self, fn, *args):
        self.submitted += 1
        future = concurrent.futures.Future()
        if self.submitted <= self.n:
            future.set_result(fn(*args))
        elif self.submitted == self.n + 1:
            future.set_exception(RuntimeError("a worker died"))
        self.futures.append(future)
        return future


def test_a_failed_task_cancels_the_rest_and_raises():
    executor = Refusing(2)
    with pytest.raises(RuntimeError, match="a worker died"):
        grainsort.sweep(SWEEP, executor=executor, chunksize=1)
    assert executor.submitted == 6
    pending = executor.futures[3:]
    assert pending and all(f.cancelled() for f in pending)


def test_an_interrupt_cancels_the_tasks_not_started():
    # Ctrl-C while the parent waits arrives as KeyboardInterrupt in it; here the progress
    # callback raises it after the first task, with the other five not yet started.
    executor = Refusing(1)
    executor.submit = lambda fn, *args: _first_only(executor, fn, *args)

    def interrupt(done, total):
        if done:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        grainsort.sweep(SWEEP, executor=executor, chunksize=1, progress=interrupt)
    assert len(executor.futures) == 6 and [f.cancelled() for f in executor.futures] == [False] + [True] * 5


def _first_only(executor, fn, *args):
    """A future that is done for the first task and never starts for the others."""
    future = concurrent.futures.Future()
    if not executor.futures:
        future.set_result(fn(*args))
    executor.futures.append(future)
    return future


def test_a_bad_sweep_is_refused_before_anything_is_submitted():
    executor = Refusing(100)
    with pytest.raises(grainsort.SceneError, match="slope_deg = 95.0"):
        grainsort.sweep({"axes": {"slope_deg": [20.0, 95.0]}}, executor=executor)
    assert executor.submitted == 0


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"executor": "pool"}, TypeError, "concurrent.futures.Executor"),
        ({"executor": concurrent.futures.ThreadPoolExecutor(1), "jobs": 2}, ValueError, "jobs"),
        ({"executor": concurrent.futures.ThreadPoolExecutor(1), "chunksize": 0}, ValueError, "chunksize"),
        ({"executor": concurrent.futures.ThreadPoolExecutor(1), "chunksize": 1.5}, ValueError, "chunksize"),
        ({"executor": concurrent.futures.ThreadPoolExecutor(1), "chunksize": True}, ValueError, "chunksize"),
        ({"chunksize": 2}, ValueError, "executor"),
        ({"progress": print}, ValueError, "executor"),
    ],
)
def test_arguments_are_checked(kwargs, error, match):
    with pytest.raises(error, match=match):
        grainsort.sweep(SWEEP, **kwargs)


def test_dask_local_cluster_gives_the_records_of_threads(threads):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster, distributed.Client(cluster) as client:
        records = grainsort.sweep(SWEEP, executor=client.get_executor(), chunksize=2)
    assert [strip(r) for r in records] == threads


class Recording(concurrent.futures.ProcessPoolExecutor):
    """A process pool that keeps the futures it hands out."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.futures = []

    def submit(self, *args, **kwargs):
        future = super().submit(*args, **kwargs)
        self.futures.append(future)
        return future


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(), reason="signals need the main thread")
def test_ctrl_c_stops_waiting_at_once_and_cancels_what_has_not_started():
    import time

    # Eight scenes of 20 000 cells with a budget of 3000 steps each (about a second), one per task,
    # on two workers: Ctrl-C at 0.5 s, while the first ones run.
    slow = {"base": {"grid": {"cells": 20000}, "time": {"end": 1e9}, "solver": {"max_steps": 3000},
                     "output": {"profiles": "final"}},
            "axes": {"slope_deg": [12.0, 12.5, 13.0, 13.5, 14.0, 14.5, 15.0, 15.5]}}
    done_at_signal = []

    def ctrl_c(signum, frame):
        done_at_signal.append(sum(f.done() for f in pool.futures))
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, ctrl_c)
    try:
        with Recording(2, mp_context=multiprocessing.get_context("spawn")) as pool:
            pool.submit(int).result()  # the workers are up
            pool.futures.clear()
            timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
            start = time.perf_counter()
            timer.start()
            with pytest.raises(KeyboardInterrupt):
                grainsort.sweep(slow, executor=pool, chunksize=1)
            caught = time.perf_counter() - start
            timer.join()
            states = [f.cancelled() for f in pool.futures]
    finally:
        signal.signal(signal.SIGINT, previous)
    assert 0.5 <= caught < 0.6, f"KeyboardInterrupt {caught:.2f} s after the start, the signal at 0.5 s"
    # Besides the tasks done by then, the pool had handed a few to its workers (running, or queued
    # in their pipe: at most four for two workers); every other one is cancelled before it starts.
    started = states.count(False)
    assert len(states) == 8 and states == [False] * started + [True] * (8 - started), states
    assert started <= done_at_signal[0] + 4 and started < 8, (started, done_at_signal)
