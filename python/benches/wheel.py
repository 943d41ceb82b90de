"""The binary wheel (baseline x86-64) against the build from source (x86-64-v3), side by side in one
run, for docs/benchmarks/python.md ("The wheel"):

    python python/benches/wheel.py WHEEL_PYTHON SOURCE_PYTHON [ROUNDS]

WHEEL_PYTHON is the interpreter of a venv with the wheel installed (scripts/wheel-check.sh makes one),
SOURCE_PYTHON that of a venv with `pip install ./python`. Each round runs, for each scene, a process of
each interpreter in turn that makes one warm-up call of grainsort.simulate and then the fastest of
calls totalling about 0.5 s; the fastest wall and CPU times (time.process_time, all threads) over the
rounds are reported, with the steps and t_0.99 of each build (the builds round the band solve
differently, which can move the step count a little and t_0.99 in its last digits).
"""

import json
import subprocess
import sys

SCENES = {
    "default scene (dry 25°, N = 200, to the steady state)": {},
    "dry 15°, N = 1000, to 99 %": {"slope_deg": 15.0, "grid.cells": 1000, "time.end": 1e7,
                                   "time.stop_at_progress": 0.99},
}
CALL = """
import json, sys, time, grainsort
overrides = json.loads(sys.argv[1])
grainsort.simulate(overrides=overrides)
best, cpu, spent, calls = float("inf"), float("inf"), 0.0, 0
while spent < 0.5 or calls < 3:
    t0, c0 = time.perf_counter(), time.process_time()
    run = grainsort.simulate(overrides=overrides)
    t, c = time.perf_counter() - t0, time.process_time() - c0
    best, cpu, spent, calls = min(best, t), min(cpu, c), spent + t, calls + 1
print(json.dumps({"seconds": best, "cpu": cpu, "steps": run.stats["steps"], "t99": run.t_progress.get(0.99)}))
"""


def main(wheel, source, rounds=8):
    builds = {"wheel (x86-64)": wheel, "source (x86-64-v3)": source}
    best = {}
    for _ in range(int(rounds)):
        for scene, overrides in SCENES.items():
            for build, python in builds.items():
                out = subprocess.run([python, "-c", CALL, json.dumps(overrides)], check=True, capture_output=True,
                                     text=True).stdout
                r = json.loads(out)
                key = (scene, build)
                if key not in best:
                    best[key] = r
                best[key]["seconds"] = min(best[key]["seconds"], r["seconds"])
                best[key]["cpu"] = min(best[key]["cpu"], r["cpu"])
    for scene in SCENES:
        w, s = best[(scene, "wheel (x86-64)")], best[(scene, "source (x86-64-v3)")]
        print(json.dumps({"scene": scene, "wheel_s": w["seconds"], "source_s": s["seconds"],
                          "ratio": w["seconds"] / s["seconds"], "wheel_cpu_s": w["cpu"], "source_cpu_s": s["cpu"],
                          "cpu_ratio": w["cpu"] / s["cpu"], "steps": [w["steps"], s["steps"]],
                          "t99": [w["t99"], s["t99"]]}))


if __name__ == "__main__":
    main(*sys.argv[1:])
