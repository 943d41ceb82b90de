"""What docs/benchmarks/sweep.md quotes of grainsort.sweep on 10⁵ scenes (1000 slopes × 100 α,
N = 20, τ_end = 50, jobs = 2): a thread ticks every 10 ms and Ctrl-C is sent 3 s in; prints the
longest gap of the ticks (the GIL held), how long after the signal KeyboardInterrupt came, and the
peak RSS. Run it with the grainsort to measure first on the path, e.g. an older build's through
PYTHONPATH, then this one's:

    python python/benches/first_scene.py
"""

import os
import resource
import signal
import threading
import time

import grainsort

SWEEP = {
    "base": {"grid": {"cells": 20}, "time": {"end": 50.0}},
    "axes": {
        "slope_deg": {"from": 20.0, "to": 30.0, "count": 1000},
        "alpha": {"from": 0.5, "to": 2.0, "count": 100},
    },
}


def main():
    signal.signal(signal.SIGINT, signal.default_int_handler)
    gap, stop, sent = [0.0], threading.Event(), []

    def tick():
        last = time.perf_counter()
        while not stop.is_set():
            time.sleep(0.01)
            now = time.perf_counter()
            gap[0], last = max(gap[0], now - last), now

    def ctrl_c():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    ticker, timer = threading.Thread(target=tick), threading.Timer(3.0, ctrl_c)
    ticker.start()
    timer.start()
    start = time.perf_counter()
    try:
        grainsort.sweep(SWEEP, jobs=2)
    except KeyboardInterrupt:
        pass
    caught = time.perf_counter()
    stop.set()
    ticker.join()
    timer.join()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"Ctrl-C sent {sent[0] - start:.2f} s in, KeyboardInterrupt {caught - sent[0]:.3f} s after it; "
        f"longest gap of the ticks {gap[0]:.3f} s; peak RSS {peak:.0f} MB"
    )


if __name__ == "__main__":
    main()
