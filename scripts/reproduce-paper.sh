#!/usr/bin/env bash
# Regenerates every figure of docs/paper-reproduction.md: runs the sweeps of scenes/paper and
# scenes/studies into out/paper/NAME (resuming whatever is already there) and copies their
# SVG plots to docs/figures/: NAME-{profiles,centroids}.svg for the paper's studies and
# NAME-sweep.svg for the parameter studies.
# Usage: scripts/reproduce-paper.sh [--jobs J]   (from the repository root)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
mkdir -p docs/figures
for sweep in scenes/paper/*.toml scenes/studies/*.toml; do
    name=$(basename "$sweep" .toml)
    start=$(date +%s%N)
    ./target/release/grainsort sweep "$sweep" --out "out/paper/$name" --quiet "$@" >/dev/null
    printf '%-22s %6d ms\n' "$name" $((($(date +%s%N) - start) / 1000000))
    case "$sweep" in
        scenes/paper/*) plots="profiles centroids" ;;
        *) plots="sweep" ;;
    esac
    for plot in $plots; do
        cp "out/paper/$name/$plot.svg" "docs/figures/$name-$plot.svg"
    done
done
