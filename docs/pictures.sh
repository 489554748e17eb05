#!/usr/bin/env bash
# Regenerates the pictures of the README and the book (docs/src/pictures/) from the real
# program: a run's plots, a sweep's severity curve, the three Pixy2 views with the line
# program's vectors (composed as a video frame) and run.mcap drawn from its own messages.
# A few minutes on a 2-core machine without a GPU. Run from anywhere: ./docs/pictures.sh
set -euo pipefail
cd "$(dirname "$0")/.."
pics=docs/src/pictures
mkdir -p "$pics"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

cargo build --release
bin=target/release/pixytrack

# The trajectory and error plots of `cargo run --release` (paper-fig5 as shipped, 20 s).
"$bin" run --quiet --no-video --out "$work/run"
cp "$work/run/plots/trajectory.png" "$pics/trajectory.png"
cp "$work/run/plots/errors.png" "$pics/errors.png"

# A severity curve: pixel noise on every camera (docs/severity-picture.toml, 10 runs of 10 s).
"$bin" sweep docs/severity-picture.toml --quiet --out "$work/sweep"
cp "$work/sweep/plots/severity.png" "$pics/severity.png"

# The three views with their vectors, and run.mcap drawn as a player shows it: tests that
# render them and check what they show, and with UPDATE_DOCS=1 write them here.
UPDATE_DOCS=1 cargo test --release --test it -- --exact docs::picture_of_the_three_views \
  mcap::picture_of_the_scene_from_the_file

# Smaller files, the same pixels.
python3 docs/shrink-png.py "$pics"/*.png
ls -l "$pics"
du -ch "$pics"/*.png | tail -1
