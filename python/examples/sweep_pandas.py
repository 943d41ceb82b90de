"""A sweep read into pandas: the time to 95 % sorting over slope and size ratio, as a table and
a plot. The records are those of the command line's results.jsonl; pandas.json_normalize
flattens their nested fields (t_progress.0.95, final_centroids.z_a, stats.steps, …).

    python sweep_pandas.py [OUT.png]          # needs pandas and matplotlib
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

import grainsort  # noqa: E402

SWEEP = {
    "base": {"grid": {"cells": 200}, "time": {"end": 1e6, "stop_at_progress": 0.95}},
    "axes": {
        "slope_deg": {"from": 20.0, "to": 30.0, "count": 6},
        "size_ratio": [1.1, 1.2, 1.4],
    },
}


def main(out="sweep_pandas.png"):
    records = grainsort.sweep(SWEEP)  # in parallel, one thread per core
    table = pd.json_normalize(records, sep=":")
    table = table.rename(columns={"parameters:slope_deg": "slope_deg", "parameters:size_ratio": "size_ratio",
                                  "t_progress:0.95": "t_95", "stats:steps": "steps"})
    print(table[["slope_deg", "size_ratio", "status", "t_95", "separation", "steps", "wall_seconds"]].to_string())
    t95 = table.pivot(index="slope_deg", columns="size_ratio", values="t_95")
    print("\nt_0.95 by slope (rows) and size ratio (columns):")
    print(t95.round(0).to_string())
    ax = t95.plot(marker="o", logy=True, figsize=(6, 4))
    ax.set(xlabel="slope φ (°)", ylabel="t_0.95", title="Time to 95 % sorting (dry, N = 200)")
    ax.legend(title="r_A/r_B")
    ax.grid(alpha=0.3, which="both")
    plt.tight_layout()
    plt.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
