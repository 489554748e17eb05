"""Camera images: the views a simulation holds are the frames `pixytrack render` writes."""

import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

import pixytrack
from conftest import gpu_or_skip, read_png, set_args

IDEAL = {"plant.model": "kinematic", "sensors.camera.model": "ideal", "duration": 1}


def test_images_equal_the_cli_render_at_the_start(cli, tmp_path):
    gpu_or_skip()
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=IDEAL))
    views = sim.images()
    assert views.shape == (3, 208, 316, 3) and views.dtype == np.uint8
    assert views.flags.writeable
    cli("render", "paper-fig5", "--at", 0, *set_args(IDEAL), "--out", tmp_path)
    for i in range(3):
        png = read_png(tmp_path / f"pixy{i + 1}.png")
        assert png.shape[:2] == (208, 316)
        assert np.array_equal(views[i], png[..., :3]), f"camera {i + 1}"


def test_images_equal_the_cli_render_later_in_the_run(cli, tmp_path):
    # `pixytrack render --at T` runs the scenario's controller to T; so does step().
    gpu_or_skip()
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=IDEAL))
    while sim.t + 1e-9 < 0.5:
        sim.step()
    assert sim.t == 0.5
    views = sim.images()
    cli("render", "paper-fig5", "--at", 0.5, *set_args(IDEAL), "--out", tmp_path)
    for i in range(3):
        png = read_png(tmp_path / f"pixy{i + 1}.png")
        assert np.array_equal(views[i], png[..., :3]), f"camera {i + 1}"
    # The robot has moved: the views are not those of the start.
    first = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=IDEAL)).images()
    assert not np.array_equal(first, views)


def test_working_images_are_what_the_line_program_reads():
    gpu_or_skip()
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=IDEAL))
    sim.step()
    work = sim.images(working=True)
    assert work.shape == (3, 104, 636) and work.dtype == np.uint8
    video = sim.images()
    # The ideal camera's working image is its video view read as the grabber reads the
    # sensor: row r from the greens of video row 2r, column c of sensor column c (video
    # column c // 2).
    green = video[:, ::2, :, 1]
    assert np.array_equal(work[:, :, :632], np.repeat(green, 2, axis=2))


def test_a_simulation_renders_its_video_frame():
    gpu_or_skip()
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=IDEAL))
    before = sim.render()
    sim.step()
    after = sim.render()
    assert before.dtype == np.uint8 and before.shape == after.shape and before.shape[2] == 3
    assert before.shape[0] > 208 and not np.array_equal(before, after)


def test_camera_features_with_intersections_and_barcodes_match_their_json():
    import json

    from conftest import REPO

    gpu_or_skip()
    sc = pixytrack.Scenario.load(
        REPO / "assets/scenarios/tracks/demo-fork.toml",
        set={"plant.model": "kinematic", "sensors.camera.model": "ideal"},
    )
    sim = pixytrack.Simulation(sc)
    seen = set()
    for _ in range(520):
        obs = sim.step()
        cams = obs["cameras"]
        if any(c["intersections"] for c in cams):
            seen.add("intersections")
        if any(c["barcodes"] for c in cams):
            seen.add("barcodes")
        assert cams == json.loads(sim._features_json())
        if len(seen) == 2:
            break
    assert seen == {"intersections", "barcodes"}


def _camera_run_stderr(env):
    """The stderr of a fresh interpreter that imports pixytrack and renders one camera tick."""
    code = (
        "import os, pixytrack\n"
        "sc = pixytrack.Scenario.load('paper-fig5', set={'plant.model': 'kinematic',"
        " 'sensors.camera.model': 'ideal', 'duration': 0.1})\n"
        "sim = pixytrack.Simulation(sc, seed=0)\n"
        "sim.step()\n"
        "print(os.environ.get('XDG_RUNTIME_DIR'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip(), out.stderr


def test_a_headless_gpu_context_prints_no_runtime_dir_warning():
    gpu_or_skip()
    # Without XDG_RUNTIME_DIR, Mesa's device-select layer made libwayland print
    # "error: XDG_RUNTIME_DIR is invalid or not set" for every GPU context of the package.
    env = {k: v for k, v in os.environ.items() if k != "XDG_RUNTIME_DIR"}
    seen, err = _camera_run_stderr(env)
    assert "XDG_RUNTIME_DIR" not in err, err
    assert seen.startswith("/") and os.path.basename(seen) == f"pixytrack-runtime-{os.getuid()}"
    assert (os.stat(seen).st_mode & 0o777) == 0o700
    # An absolute value is the user's and is kept.
    mine = tempfile.mkdtemp(prefix="pixytrack-test-runtime-")
    try:
        seen, err = _camera_run_stderr({**env, "XDG_RUNTIME_DIR": mine})
        assert seen == mine
        assert "XDG_RUNTIME_DIR" not in err, err
    finally:
        shutil.rmtree(mine, True)
