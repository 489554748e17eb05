"""The Gymnasium environment pixytrack/LineFollow-v0."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pixytrack  # noqa: F401  (registers the environment)
from conftest import FAST, gpu_or_skip

ENV = "pixytrack/LineFollow-v0"


def make(observation="features", **kw):
    kw.setdefault("set", dict(FAST, duration=2))
    return gym.make(ENV, scenario="paper-fig5", observation=observation, **kw)


@pytest.mark.parametrize("observation", ["features", "state"])
def test_check_env(observation):
    gpu_or_skip()  # the rgb_array frame renders the overview
    env = make(observation, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_check_env_images():
    gpu_or_skip()
    env = make("images", set={"plant.model": "kinematic", "sensors.camera.model": "ideal",
                              "duration": 0.5})
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3, 104, 636) and obs.dtype == np.uint8
    assert obs.std() > 0  # the line and the floor are both in view


def test_reward_is_progress_minus_the_cross_track_penalty():
    env = make(cross_track_weight=3.0)
    obs, info = env.reset(seed=0)
    dt = 1 / 60
    p = info["progress"]
    total = 0.0
    for _ in range(30):
        obs, r, term, trunc, info = env.step(np.array([0.3, 0.32], dtype=np.float32))
        assert r == pytest.approx((info["progress"] - p) - 3.0 * abs(info["cross_track"]) * dt)
        p = info["progress"]
        total += r
    assert info["progress"] > 0.05  # it moved forward along the route


def test_truncation_at_the_duration_and_termination_off_the_floor():
    env = make(set=dict(FAST, duration=0.5))
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(np.array([0.2, 0.2]))
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and info["outcome"] == "ok"
    assert steps == 31 and info["t"] == pytest.approx(0.5)

    env = make(set=dict(FAST, duration=20))
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.array([-1.0, -1.0]))
        if term or trunc:
            break
    assert term and not trunc and info["outcome"] == "left_floor"


def test_bad_actions_raise():
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="must be finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"must be finite, got \[0.5, inf\]"):
        env.step([0.5, np.inf])
    for bad, shape in [(np.array([0.1, 0.2, 0.3]), r"\(3,\)"), (np.zeros((2, 1)), r"\(2, 1\)"),
                       (np.float32(0.5), r"\(\)"), ([0.1], r"\(1,\)"), ("ab", r"\(\)"),
                       ([[0.1, 0.2]], r"\(1, 2\)"), (None, r"\(\)")]:
        with pytest.raises(ValueError, match=r"action: expected shape \(2,\), got " + shape):
            env.step(bad)
    with pytest.raises(ValueError, match="observation"):
        gym.make(ENV, observation="pixels")
    # Nothing of the above moved the robot.
    assert env.unwrapped._sim.t == 0.0


def test_actions_of_any_float_type_are_clipped_to_one():
    def first_steps(action):
        env = make(observation="state")
        env.reset(seed=0)
        return [env.step(action)[0] for _ in range(5)]

    want = first_steps(np.array([1.0, 0.5], dtype=np.float32))
    for a in [np.array([1.0, 0.5]), [1.0, 0.5], (1.0, 0.5), np.array([1, 0.5], np.float16),
              np.array([7.0, 0.5]), [1e9, 0.5]]:
        got = first_steps(a)
        assert all(np.array_equal(x, y) for x, y in zip(got, want)), a
    assert not np.array_equal(first_steps([0.9, 0.5])[-1], want[-1])


def test_each_step_gives_a_fresh_writable_array():
    env = make()
    first, _ = env.reset(seed=0)
    kept = [first, *(env.step(np.array([0.3, 0.32]))[0] for _ in range(20))]
    copies = [o.copy() for o in kept]
    env.step(np.array([0.3, 0.32]))
    assert all(np.array_equal(o, c) for o, c in zip(kept, copies))
    assert not all(np.array_equal(kept[0], o) for o in kept[1:])
    kept[-1][0, 0] = 0.5  # writable, and no other observation shares its memory
    assert all(np.array_equal(o, c) for o, c in zip(kept[:-1], copies[:-1]))


def test_stepping_after_the_end_raises():
    env = make(set=dict(FAST, duration=0.1))
    env.reset(seed=0)
    while not any(env.step(np.array([0.2, 0.2]))[2:4]):
        pass
    with pytest.raises(RuntimeError, match="the run has ended"):
        env.step(np.array([0.2, 0.2]))
    env.reset(seed=0)
    env.step(np.array([0.2, 0.2]))


def test_seeded_episodes_repeat():
    def episode(seed):
        env = make(set=dict(FAST, duration=1, **{"imu.gyro_noise_density": 0.01}),
                   observation="state")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(20):
            out.append(env.step(np.array([0.3, 0.3]))[0])
        return np.array(out)

    assert np.array_equal(episode(5), episode(5))
    assert not np.array_equal(episode(5), episode(6))


def test_async_vector_env_steps_four_environments():
    envs = gym.make_vec(
        ENV,
        num_envs=4,
        vectorization_mode="async",
        scenario="paper-fig5",
        observation="features",
        set=dict(FAST, duration=1),
    )
    try:
        obs, _ = envs.reset(seed=1)
        assert obs.shape == (4, 3, 5)
        for _ in range(10):
            obs, r, term, trunc, info = envs.step(np.full((4, 2), 0.3, dtype=np.float32))
        assert obs.shape == (4, 3, 5) and r.shape == (4,)
        assert np.all(info["t"] == 0.167)  # tick 10 falls on physics step 167
    finally:
        envs.close()


def test_render_rgb_array():
    gpu_or_skip()
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.3, 0.3]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
