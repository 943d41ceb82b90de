"""The source's slope series, Figs. 3 and 4: final concentration profiles c_A, c_B against
height, and the centroids z_A, z_B against time, at 20°, 26° and 30° (dry model, r_A/r_B = 1.1
as in scenes/paper/fig3-slope-dry.toml; see docs/paper-reproduction.md).

    python slope_series.py [OUT.png]          # needs matplotlib (pip install matplotlib)
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import grainsort  # noqa: E402

# The base of scenes/paper/fig3-slope-dry.toml, as a dict.
BASE = {
    "model": "dry",
    "size_ratio": 1.1,
    "grid": {"cells": 400},
    "time": {"end": 6000.0, "output_count": 100, "spacing": "log"},
    "output": {"profiles": "final"},
}
SLOPES = [20.0, 26.0, 30.0]


def main(out="slope_series.png"):
    fig, (profiles, centroids) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    for slope, colour in zip(SLOPES, ["tab:blue", "tab:orange", "tab:green"]):
        run = grainsort.simulate(BASE, overrides={"slope_deg": slope})
        label = f"φ = {slope:g}°"
        # Fig. 3: the profiles at the final time, height up the vertical axis.
        profiles.plot(run.c_a[-1], run.z, color=colour, label=label)
        profiles.plot(run.c_b[-1], run.z, color=colour, linestyle="--")
        # Fig. 4: the centroids against τ (τ = 0 left out of the log axis).
        c = run.centroids
        later = c["tau"] > 0
        centroids.plot(c["tau"][later], c["z_a"][later], color=colour, label=label)
        centroids.plot(c["tau"][later], c["z_b"][later], color=colour, linestyle="--")
        print(f"{label}: t_0.95 = {run.t_progress.get(0.95, float('nan')):.0f}, "
              f"z_A − z_B = {c['z_a'][-1] - c['z_b'][-1]:.3f} at τ = {run.tau[-1]:g}")
    profiles.set(xlabel="volume concentration", ylabel="z = y/h",
                 title="Final profiles at τ = 6000 (Fig. 3): c_A solid, c_B dashed")
    centroids.set(xscale="log", xlabel="τ", ylabel="centroid z", title="Centroids (Fig. 4): z_A solid, z_B dashed")
    profiles.legend(loc="lower center", bbox_to_anchor=(0.72, 0.02), fontsize=8)
    centroids.legend(loc="upper left", fontsize=8)
    for ax in (profiles, centroids):
        ax.grid(alpha=0.3)
    fig.suptitle("grainsort: dry model, r_A/r_B = 1.1, N = 400")
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
