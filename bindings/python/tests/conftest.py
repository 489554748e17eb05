"""Shared helpers: the repository's `pixytrack` command (built by `cargo test --release` or
`cargo build --release`) to compare the binding with, and fast scenario overrides."""

import atexit
import csv
import math
import os
import pathlib
import shutil
import subprocess
import tempfile

import pytest

# With XDG_RUNTIME_DIR unset (or not absolute), Mesa's device-select Vulkan layer makes
# libwayland print "error: XDG_RUNTIME_DIR is invalid or not set in the environment." for every
# GPU context. The package sets it at import when it is unset (see `_quiet_headless_vulkan`);
# this test process sets it for itself first, before any test starts a GPU thread, so that the
# tests' folder is removed at exit.
if not os.environ.get("XDG_RUNTIME_DIR", "").startswith("/"):
    _runtime = tempfile.mkdtemp(prefix="pixytrack-runtime-")
    atexit.register(shutil.rmtree, _runtime, True)
    os.environ["XDG_RUNTIME_DIR"] = _runtime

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


def read_png(path):
    """An 8-bit RGB or RGBA PNG (not interlaced) as a uint8 array (H, W, channels): the few
    lines of decoding the comparisons need, without an imaging package."""
    import struct
    import zlib

    import numpy as np

    data = pathlib.Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, hdr = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + n]
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, color, _, _, interlace = hdr
    assert depth == 8 and color in (2, 6) and interlace == 0, hdr
    ch = 3 if color == 2 else 4
    raw = zlib.decompress(idat)
    stride = w * ch
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1)
        line = line.astype(np.int32)
        cur = np.zeros(stride, dtype=np.int32)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        else:
            for x in range(stride):
                a = cur[x - ch] if x >= ch else 0
                b = prev[x]
                c = prev[x - ch] if x >= ch else 0
                if f == 1:
                    p = a
                elif f == 3:
                    p = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (line[x] + p) & 255
        out[y] = cur
        prev = cur
    return out.reshape(h, w, ch)
