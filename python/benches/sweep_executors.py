"""A sweep of small scenes on grainsort's threads and on Python executors, side by side in one run,
for docs/benchmarks/sweep.md.

    python python/benches/sweep_executors.py [SCENES] [ROUNDS]     # default 1000 scenes, 3 rounds

The scenes are those of benches/sweep/sweep.toml, cut to SCENES (the default scene, N = 200, to
τ = 500 with 5 outputs and no profiles kept: about 2 ms each). Each round runs, in this order: a loop
of grainsort.simulate over the scenes in this process; sweep(jobs=1); sweep(jobs=2); sweep on a
2-worker ProcessPoolExecutor (default chunks, and one scene per task); sweep on a 2-worker Dask
LocalCluster (processes, one thread each; default chunks, and one scene per task). The executors are
started and warmed once before the rounds; their start-up is given apart. Each configuration's
fastest round is reported: wall seconds and scenes per second, and the CPU time of this process and
of the executor's worker processes together (user + system, from /proc), whose excess over the
loop's, per scene, is the overhead each scene costs beyond its own solve: CPU time moves far less
than wall time on a machine that other jobs load.
"""

import concurrent.futures
import json
import os
import sys
import time

import grainsort


def study(scenes):
    # benches/sweep/sweep.toml, with as many size ratios as make `scenes`.
    slopes = 10
    ratios = max(1, scenes // slopes)
    return {
        "base": {"grid": {"cells": 200}, "time": {"end": 500.0, "output_count": 5},
                 "output": {"profiles": "none"}},
        "axes": {"slope_deg": {"from": 20.0, "to": 30.0, "count": slopes},
                 "size_ratio": {"from": 1.05, "to": 1.5, "count": ratios}},
    }


TICK = os.sysconf("SC_CLK_TCK")


def cpu(pids):
    """User + system CPU seconds of the processes `pids` (all their threads), from /proc."""
    total = 0.0
    for pid in pids:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / TICK
    return total


def main(scenes=1000, rounds=3):
    scenes, rounds = int(scenes), int(rounds)
    spec = study(scenes)
    overrides = [r["parameters"] for r in grainsort.sweep(spec, jobs=2)]
    n = len(overrides)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} at the start; {n} scenes",
          file=sys.stderr)

    t0 = time.perf_counter()
    pool = concurrent.futures.ProcessPoolExecutor(2)
    grainsort.sweep(spec, executor=pool)
    pool_start = time.perf_counter() - t0
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        Client = None
    if Client is not None:
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                               host="127.0.0.1")
        client = Client(cluster)
        dask = client.get_executor()
        grainsort.sweep(spec, executor=dask)
        dask_start = time.perf_counter() - t0
        dask_pids = list(client.run(os.getpid).values())
    pool_pids = list(pool._processes)

    base = spec["base"]
    me = [os.getpid()]
    runs = {
        "loop": (me, lambda: [grainsort.simulate(base, overrides=o) for o in overrides]),
        "jobs=1": (me, lambda: grainsort.sweep(spec, jobs=1)),
        "jobs=2": (me, lambda: grainsort.sweep(spec, jobs=2)),
        "ProcessPoolExecutor(2)": (me + pool_pids, lambda: grainsort.sweep(spec, executor=pool)),
        "ProcessPoolExecutor(2), chunksize=1": (me + pool_pids, lambda: grainsort.sweep(spec, executor=pool, chunksize=1)),
    }
    if Client is not None:
        runs["Dask LocalCluster(2)"] = (me + dask_pids, lambda: grainsort.sweep(spec, executor=dask))
        runs["Dask LocalCluster(2), chunksize=1"] = (me + dask_pids,
                                                     lambda: grainsort.sweep(spec, executor=dask, chunksize=1))
    best = {name: float("inf") for name in runs}
    best_cpu = {name: float("inf") for name in runs}
    for _ in range(rounds):
        for name, (pids, call) in runs.items():
            t0, c0 = time.perf_counter(), cpu(pids)
            call()
            best[name] = min(best[name], time.perf_counter() - t0)
            best_cpu[name] = min(best_cpu[name], cpu(pids) - c0)
    loop = best_cpu["loop"]
    for name in runs:
        print(json.dumps({"run": name, "wall": best[name], "scenes_per_s": n / best[name], "cpu": best_cpu[name],
                          "cpu_ms_per_scene": best_cpu[name] / n * 1e3,
                          "overhead_ms_per_scene": (best_cpu[name] - loop) / n * 1e3}))
    print(json.dumps({"pool_start_s": pool_start, "dask_start_s": dask_start if Client is not None else None,
                      "load_end": os.getloadavg()}))
    pool.shutdown()
    if Client is not None:
        client.close()
        cluster.close(timeout=10)


if __name__ == "__main__":
    main(*sys.argv[1:])
