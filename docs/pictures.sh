#!/usr/bin/env bash
# Regenerates the pictures of the README and the book (docs/src/pictures/) from the real
# program: a run's plots, a sweep's severity curve and the three Pixy2 views with the line
# program's vectors (composed as a video frame); with PICTURES_MCAP=1 also run.mcap drawn
# from its own messages.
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

# The three views with their vectors: a test that renders them, checks that each view has
# its main vector, and with UPDATE_DOCS=1 writes the picture here.
UPDATE_DOCS=1 cargo test --release --test it -- --exact docs::picture_of_the_three_views

# run.mcap drawn as a player shows it (run-mcap.png) comes from its own test in the same way,
# `UPDATE_DOCS=1 cargo test --release --test it mcap::picture`, run only when asked
# (PICTURES_MCAP=1): with the Pixy2 camera model's sensor noise in its three views the PNG
# is about 0.4 MB, four times the one kept.
if [ "${PICTURES_MCAP:-0}" = 1 ]; then
  UPDATE_DOCS=1 cargo test --release --test it -- --exact mcap::picture_of_the_scene_from_the_file
fi

# Smaller files, the same pixels.
python3 docs/shrink-png.py "$pics"/*.png
ls -l "$pics"
du -ch "$pics"/*.png | tail -1
