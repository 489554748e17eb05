"""The step API against the CLI: the same simulation, row for row; determinism; bad input."""

import math
import threading

import numpy as np
import pytest

import pixytrack
from conftest import FAST, cell, read_log, same, set_args


def cli_log(cli, tmp_path, overrides):
    out = tmp_path / "cli"
    cli("run", "paper-fig5", *set_args(overrides), "--out", out, "--no-video", "--no-plots", "-q")
    return read_log(out / "log.csv")


def test_wheel_commands_of_a_cli_log_reproduce_its_poses(cli, tmp_path):
    overrides = dict(FAST, duration=3)
    cols, rows = cli_log(cli, tmp_path, overrides)
    ix = {c: i for i, c in enumerate(cols)}
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=overrides))
    first = sim.observe()
    assert (first["x"], first["y"], first["theta"]) == tuple(
        float(rows[0][ix[k]]) for k in ("x", "y", "theta")
    )
    for k in range(len(rows) - 1):
        r = rows[k]
        obs = sim.step(wheels=(float(r[ix["w_left"]]), float(r[ix["w_right"]])))
        nxt = rows[k + 1]
        assert obs["t"] == pytest.approx(float(nxt[ix["t"]]), abs=1e-12)
        for key in ("x", "y", "theta"):
            assert abs(obs[key] - float(nxt[ix[key]])) <= 1e-12, (k, key)
    assert len(rows) == 181


@pytest.mark.parametrize(
    "overrides",
    [
        dict(FAST, duration=3),
        # The rapier plant with DC motors (the scenario's own plant), ideal sensing.
        {"sensors.model": "geometric", "duration": 1.5},
    ],
    ids=["kinematic", "rapier"],
)
def test_the_scenario_controller_reproduces_the_cli_rows_exactly(cli, tmp_path, overrides):
    cols, rows = cli_log(cli, tmp_path, overrides)
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=overrides))
    got = []
    while not sim.done:
        obs, row = sim.step_row()
        got.append(row)
        if not sim.done:
            assert obs["outcome"] is None
    assert obs["outcome"] == "ok"
    assert len(got) == len(rows)
    for k, (mine, theirs) in enumerate(zip(got, rows)):
        assert list(mine) == cols
        for c, text in zip(cols, theirs):
            assert same(mine[c], cell(text)), (k, c, mine[c], text)


def test_step_returns_the_next_ticks_observation():
    sc = pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=1))
    sim = pixytrack.Simulation(sc)
    obs, row = sim.step_row()
    assert row["t"] == 0.0
    # Tick k falls on the first 1 ms physics step at or after k / 60 s.
    assert obs["t"] == 0.017
    assert obs == sim.observe()
    for key in ("e1", "e2", "e3", "mode", "cameras", "enc_left", "enc_right", "gyro", "s",
                "cross_track", "heading_error", "outcome"):
        assert key in obs
    cams = obs["cameras"]
    assert len(cams) == 3
    assert set(cams[1]) >= {"main", "vectors", "intersections", "barcodes"}
    assert cams[1]["main"] is not None and cams[1]["main"]["index"] >= 0


def test_same_seed_same_observations_other_seed_differs():
    noisy = dict(FAST, duration=1, **{"imu.gyro_noise_density": 0.01})
    sc = pixytrack.Scenario.load("paper-fig5", set=noisy)
    rng = np.random.default_rng(1)
    actions = rng.uniform(5, 15, size=(40, 2))

    def episode(seed):
        sim = pixytrack.Simulation(sc, seed=seed)
        return [sim.observe()] + [sim.step(wheels=a) for a in actions]

    a, b, c = episode(3), episode(3), episode(4)
    assert a == b
    assert [o["gyro"] for o in a] != [o["gyro"] for o in c]
    # reset(seed) starts the same episode again.
    sim = pixytrack.Simulation(sc, seed=4)
    sim.step(wheels=(1.0, 2.0))
    assert sim.reset(seed=3) == a[0]
    assert [sim.step(wheels=x) for x in actions] == a[1:]
    assert sim.seed == 3


@pytest.mark.parametrize(
    "wheels",
    [(math.nan, 1.0), (1.0, math.inf), (1.0,), (1.0, 2.0, 3.0), 3.0, "ab", [[1.0, 2.0]], None],
)
def test_bad_wheel_commands_raise_value_error(wheels):
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=1)))
    if wheels is None:
        wheels = {"left": 1.0}
    with pytest.raises(ValueError, match="wheels: expected two finite numbers"):
        sim.step(wheels=wheels)
    # The simulation is untouched and still steps.
    assert sim.t == 0.0
    assert sim.step(wheels=np.array([1.0, 2.0]))["t"] > 0


def test_stepping_after_the_end_raises():
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=0.1)))
    n = 0
    while not sim.done:
        sim.step()
        n += 1
    assert n == 7  # ticks at 0, 1/60, ..., 6/60 s
    with pytest.raises(RuntimeError, match="the run has ended"):
        sim.step()
    with pytest.raises(RuntimeError, match="the run has ended"):
        sim.step(wheels=(1.0, 1.0))
    sim.reset()
    assert not sim.done


def test_driving_off_the_floor_ends_the_run():
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=20)))
    obs = sim.observe()
    while obs["outcome"] is None:
        obs = sim.step(wheels=(-40.0, -40.0))
    assert obs["outcome"] == "left_floor" == sim.outcome
    assert obs["t"] < 5


def test_images_need_camera_sensing():
    sim = pixytrack.Simulation(pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=1)))
    with pytest.raises(ValueError, match="only \"camera\" renders images"):
        sim.images()


def test_the_gil_is_released_while_running():
    # The Rust part of a run alone (no Python work before or after it to count through).
    from pixytrack._pixytrack import _run

    sc = pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=600))
    t = threading.Thread(target=_run, args=(sc,))
    count = 0
    t.start()
    while t.is_alive():
        count += 1
    t.join()
    # With the GIL held for the run, this thread could not count until it ended.
    assert count > 10_000


def test_a_simulation_steps_from_several_threads_one_at_a_time():
    sc = pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=2))
    sim = pixytrack.Simulation(sc)
    errors = []

    def work():
        for _ in range(20):
            try:
                sim.step(wheels=(10.0, 10.0))
            except RuntimeError as e:  # the end of the run
                errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert sim.t == 1.334 and not errors  # tick 80 falls on physics step 1334


def test_features_match_their_json():
    # Intersections and barcodes too: a path scenario with both, on camera sensing is slow;
    # the ideal features of geometric sensing cover main and vectors, and the dict must be
    # the serde form of the same features whatever they hold.
    import json

    sc = pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=1))
    sim = pixytrack.Simulation(sc)
    for _ in range(10):
        obs = sim.step()
        assert obs["cameras"] == json.loads(sim._features_json())


def test_step_without_an_observation():
    sc = pixytrack.Scenario.load("paper-fig5", set=dict(FAST, duration=1))
    a, b = pixytrack.Simulation(sc), pixytrack.Simulation(sc)
    for _ in range(5):
        assert a.step(wheels=(5.0, 6.0), observe=False) is None
        b.step(wheels=(5.0, 6.0))
    assert a.observe() == b.observe()
