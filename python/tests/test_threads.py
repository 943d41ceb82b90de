"""The GIL is released during every solve, and Ctrl-C interrupts a long run promptly."""

import os
import signal
import threading
import time

import pytest

import grainsort

# 10°, N = 20 000 to the steady state: minutes of work, bounded by a wall budget should the
# interrupt fail.
LONG = {
    "slope_deg": 10.0,
    "grid.cells": 20000,
    "time.end": 1e15,
    "time.spacing": "log",
    "time.stop_at_steady": 1e-7,
    "output.profiles": "final",
    "solver.max_seconds": 60.0,
}


@pytest.fixture
def default_sigint():
    """Python's own SIGINT handler (KeyboardInterrupt), whatever the runner installed."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def assert_ctrl_c_interrupts(call):
    """Ctrl-C 0.3 s into `call` raises KeyboardInterrupt within 0.1 s of the signal."""
    sent = []

    def ctrl_c():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(0.3, ctrl_c)
    start = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        call()
    caught = time.perf_counter()
    timer.join()
    assert sent, f"the call ended after {caught - start:.2f} s, before the signal"
    # The timer's thread ran while the call did: the GIL was released.
    assert sent[0] - start < 1.0, f"the signal was sent {sent[0] - start:.2f} s in, not 0.3 s: the GIL was held"
    assert caught - sent[0] < 0.1, f"KeyboardInterrupt {caught - sent[0]:.3f} s after SIGINT"


MAIN_THREAD = pytest.mark.skipif(
    threading.current_thread() is not threading.main_thread(), reason="signals need the main thread"
)


@MAIN_THREAD
def test_ctrl_c_interrupts_a_long_run_within_a_tenth_of_a_second(default_sigint):
    assert_ctrl_c_interrupts(lambda: grainsort.simulate(overrides=LONG))
    # The interrupted solve has gone: the next one runs normally.
    assert grainsort.simulate(overrides={"grid.cells": 20}).stop_reason == "steady-state"


@MAIN_THREAD
def test_ctrl_c_interrupts_the_reruns_of_verify(default_sigint):
    # 30°, N = 8000, rtol 1e-8: the base run takes about 0.25 s, its reruns (2N among them: the
    # orders at 30° are not the formal one) about 0.6 s more, so the signal at 0.3 s comes
    # during the reruns.
    scene = {
        "slope_deg": 30.0,
        "grid": {"cells": 8000},
        "solver": {"rtol": 1e-8, "atol": 1e-11},
        "output": {"profiles": "final"},
    }
    assert_ctrl_c_interrupts(lambda: grainsort.simulate(scene, verify=True))
    # The reruns stopped too: the next solve on this thread is not queued behind them.
    start = time.perf_counter()
    assert grainsort.simulate(overrides={"grid.cells": 20}).stop_reason == "steady-state"
    assert time.perf_counter() - start < 0.5


@MAIN_THREAD
def test_ctrl_c_interrupts_a_sweep(default_sigint):
    base = {
        "grid": {"cells": 20000},
        "time": {"end": 1e15, "spacing": "log", "stop_at_steady": 1e-7},
        "solver": {"max_seconds": 60.0},
        "output": {"profiles": "final"},
    }
    sweep = {"base": base, "axes": {"slope_deg": [10.0, 11.0, 12.0]}}
    assert_ctrl_c_interrupts(lambda: grainsort.sweep(sweep, jobs=2))


@MAIN_THREAD
def test_ctrl_c_interrupts_a_large_sweep_before_its_first_scene(default_sigint):
    # 10⁵ scenes: before the first runs every one is keyed, with the GIL released (the timer
    # thread that sends the signal runs meanwhile) and the interrupt watched; making the
    # scenes up front held the GIL for 15 s and more.
    sweep = {"base": {"grid": {"cells": 20}, "time": {"end": 50.0}},
             "axes": {"slope_deg": {"from": 20.0, "to": 30.0, "count": 1000},
                      "alpha": {"from": 0.5, "to": 2.0, "count": 100}}}
    assert_ctrl_c_interrupts(lambda: grainsort.sweep(sweep, jobs=2))
    start = time.perf_counter()
    assert grainsort.simulate(overrides={"grid.cells": 20}).stop_reason == "steady-state"
    assert time.perf_counter() - start < 0.5, "the interrupted sweep's worker is free again"


@MAIN_THREAD
def test_ctrl_c_interrupts_a_sensitivity_run(default_sigint):
    # 16°: at 13° and below the sensitivity right-hand side fails at τ = 0 (a SolverError), a known fault.
    overrides = {**LONG, "slope_deg": 16.0}
    assert_ctrl_c_interrupts(lambda: grainsort.sensitivity(overrides=overrides, params=["slope_deg", "size_ratio"]))


def test_two_runs_in_two_threads_overlap():
    # A run of one second (its wall budget; 20 000 cells at 12° need several) in a thread; while it runs, the main thread runs
    # Python and a whole second simulation. Were the GIL held, neither could start until the
    # long run had ended.
    long = {"slope_deg": 12.0, "grid.cells": 20000, "time.end": 1e9, "solver.max_seconds": 1.0,
            "output.profiles": "final"}
    ended = {}

    def background():
        try:
            grainsort.simulate(overrides=long)
        except grainsort.SolverError as e:
            ended["flag"] = e.flag
        ended["at"] = time.perf_counter()

    thread = threading.Thread(target=background)
    thread.start()
    time.sleep(0.2)
    beats = 0
    deadline = time.perf_counter() + 0.1
    while time.perf_counter() < deadline:
        beats += 1
    short = grainsort.simulate(overrides={"grid.cells": 100})
    short_done = time.perf_counter()
    assert thread.is_alive(), "the long run ended before the short one"
    thread.join()
    assert ended["flag"] == "WALL_BUDGET_EXCEEDED"
    assert short.stop_reason == "steady-state" and short_done < ended["at"]
    assert beats > 1000, "the main thread ran Python meanwhile"
