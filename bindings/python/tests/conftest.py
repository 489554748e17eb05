"""Shared helpers: the repository's `pixytrack` command (built by `cargo test --release` or
`cargo build --release`) to compare the binding with, and fast scenario overrides."""

import csv
import math
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]

#: The kinematic plant with ideal (geometric) sensing: fast, and what the issue's exactness
#: tests name.
FAST = {"plant.model": "kinematic", "sensors.model": "geometric"}


def cli_path():
    """The `pixytrack` binary: $PIXYTRACK_BIN, else target/release/pixytrack of this
    repository (or of $CARGO_TARGET_DIR)."""
    if os.environ.get("PIXYTRACK_BIN"):
        return pathlib.Path(os.environ["PIXYTRACK_BIN"])
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "pixytrack"


@pytest.fixture(scope="session")
def cli():
    """Runs the `pixytrack` command; skipped where it is not built, failed under CI."""
    exe = cli_path()
    if not exe.exists():
        msg = f"{exe} is not built (cargo build --release): the CLI comparisons cannot run"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)

    def run(*args, check=True):
        p = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"pixytrack {' '.join(map(str, args))}: {p.stderr}")
        return p

    return run


def set_args(overrides):
    """`--set` arguments of a dict of overrides."""
    out = []
    for k, v in overrides.items():
        out += ["--set", f"{k}={v}"]
    return out


def read_log(path):
    """log.csv as (columns, rows of cells as str)."""
    with open(path, newline="") as f:
        r = csv.reader(f)
        cols = next(r)
        return cols, list(r)


def cell(text):
    """A log.csv cell as the binding gives it: float, empty = NaN (estimate_mode stays str)."""
    if text == "":
        return math.nan
    try:
        return float(text)
    except ValueError:
        return text


def same(a, b):
    """Equal, with NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def gpu_or_skip():
    """Skips (or fails under CI) a test that needs a graphics adapter when none opens."""
    import pixytrack

    try:
        sc = pixytrack.Scenario.load(
            "paper-fig5",
            set={"sensors.camera.model": "ideal", "duration": 0.05, **{"plant.model": "kinematic"}},
        )
        pixytrack.Simulation(sc)
    except RuntimeError as e:
        if os.environ.get("CI"):
            pytest.fail(f"no graphics adapter: {e}")
        pytest.skip(f"no graphics adapter: {e}")
