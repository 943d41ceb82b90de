#!/usr/bin/env python3
"""Old against new, side by side: runs `grainsort run` of each given binary in turn, ROUNDS
times (old, new, old, new, ...), so that machine load reaches all alike, and prints each
binary's fastest CPU time (user + system, from getrusage of the child) and wall time, and the
CPU time over the first binary's.

    scripts/interleave.py ROUNDS CELLS BINARY... [-- EXTRA --set ARGUMENTS]

The scene: dry 15°, CELLS cells, to τ = 2·10⁴, no profiles or centroids written (as in
docs/benchmarks/rust-modules.md)."""
import resource
import subprocess
import sys
import tempfile
import time


def main():
    args = sys.argv[1:]
    extra = args[args.index("--") + 1:] if "--" in args else []
    args = args[: args.index("--")] if "--" in args else args
    if len(args) < 3:
        sys.exit(__doc__)
    rounds, cells, binaries = int(args[0]), args[1], args[2:]
    scene = ["slope_deg=15", f"grid.cells={cells}", "time.end=2e4", "output.profiles=none",
             "output.centroids=false"] + extra
    times = {b: [] for b in binaries}
    with tempfile.TemporaryDirectory() as out:
        for _ in range(rounds):
            for b in binaries:
                command = [b, "run", "--quiet", "--out", out] + [a for s in scene for a in ("--set", s)]
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                start = time.perf_counter()
                subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
                wall = time.perf_counter() - start
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
                times[b].append((cpu, wall))
    first = min(c for c, _ in times[binaries[0]])
    for b in binaries:
        cpu, wall = min(c for c, _ in times[b]), min(w for _, w in times[b])
        print(f"{b}: CPU {cpu * 1e3:.1f} ms, wall {wall * 1e3:.1f} ms, CPU / first {cpu / first:.3f}")


if __name__ == "__main__":
    main()
