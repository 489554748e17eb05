"""The Gymnasium environment ``pixytrack/LineFollow-v0``: follow the scenario's line with the
two wheel speeds as the action.

``gymnasium.make("pixytrack/LineFollow-v0", scenario="paper-fig5", observation="features",
set={...})`` (after ``import pixytrack``, which registers it).

- Action: ``Box(-1, 1, (2,), float32)``, ``(left, right)`` wheel speeds as fractions of
  ``robot.max_wheel_speed`` (clipped to [-1, 1]; NaN raises ``ValueError``), held over one
  control tick (1 / ``controller.rate`` s).
- Observations (``observation=``):

  - ``"features"``: ``float32`` (3, 5), per camera (front, centre, rear) the line program's
    main vector: ``[valid, x0, y0, x1, y1]``, tail and head in the 79 x 52 grid scaled to
    0..1 (all 0 while the camera has no main vector).
  - ``"images"``: ``uint8`` (3, 104, 636), the three working images the line program reads
    (the scenario is switched to ``sensors.model = "camera"`` if it is not already).
  - ``"state"``: ``float32`` (10,), ``[e1, e2, e3, fraction of sensors valid, x_odo, y_odo,
    theta_odo, w_left_meas, w_right_meas, gyro]`` (the estimate and the odometry; NaN as 0).

- Reward per step: ``r = (p_{k+1} - p_k) - c * |d_{k+1}| * dt``, with ``p`` the distance
  travelled along the route (m, backwards negative), ``d`` the cross-track distance (m),
  ``dt = 1 / controller.rate`` (s) and ``c = cross_track_weight`` (1/s, default 10).
- Terminated when the outcome becomes ``lost`` (no sensor has seen the line for 3 s),
  ``left_floor``, ``stuck``, ``diverged`` or ``controller_failed``; truncated at the
  scenario's ``duration``.
- ``render_mode="rgb_array"``: ``render()`` returns the video frame of now as
  ``pixytrack run``'s video shows it (the overview with the three camera views in a strip
  under it), ``uint8`` RGB (H, W, 3).
- ``info``: ``t`` (s), ``outcome`` (the live outcome), ``progress`` (m), ``cross_track`` (m).
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import Scenario, Simulation

#: Outcomes that end an episode as terminated.
TERMINAL_OUTCOMES = ("lost", "left_floor", "stuck", "diverged", "controller_failed")

_KINDS = {"features": 0, "state": 1, "images": 2}


class LineFollowEnv(gym.Env):
    """Line following on a pixytrack scenario (see the module's documentation)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: Any = "paper-fig5",
        observation: str = "features",
        set: Optional[Any] = None,
        render_mode: Optional[str] = None,
        cross_track_weight: float = 10.0,
    ):
        if observation not in _KINDS:
            raise ValueError(
                f"observation: {observation!r} is not one of "
                f"{', '.join(repr(k) for k in _KINDS)}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r}: only 'rgb_array' is offered")
        if not np.isfinite(cross_track_weight) or cross_track_weight < 0:
            raise ValueError("cross_track_weight: must be a finite number >= 0 (1/s)")
        if isinstance(scenario, Scenario):
            sc = scenario if set is None else scenario.with_set(set)
        else:
            sc = Scenario.load(scenario, set=set)
        if observation == "images" and sc.sensors_model != "camera":
            sc = sc.with_set({"sensors.model": "camera"})
        self.scenario = sc
        self.observation = observation
        self.render_mode = render_mode
        self.cross_track_weight = float(cross_track_weight)
        self._kind = _KINDS[observation]
        self._dt = 1.0 / sc.control_rate
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        if observation == "features":
            self.observation_space = spaces.Box(0.0, 1.0, shape=(3, 5), dtype=np.float32)
        elif observation == "state":
            self.observation_space = spaces.Box(
                -np.inf, np.inf, shape=(10,), dtype=np.float32
            )
        else:
            self.observation_space = spaces.Box(0, 255, shape=(3, 104, 636), dtype=np.uint8)
        self._shape = self.observation_space.shape
        self._dtype = self.observation_space.dtype
        self.metadata = dict(self.metadata, render_fps=int(round(sc.control_rate)))
        self._sim: Optional[Simulation] = None
        self._progress = 0.0

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        # The scenario's seed for the episode: the one given, else drawn from the env's
        # generator (so that a seeded first reset makes every later episode reproducible).
        ep_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**63))
        if self._sim is None:
            self._sim = Simulation(self.scenario, seed=ep_seed)
        else:
            self._sim.reset(seed=ep_seed)
        data, progress, cross_track, t, status = self._sim._env_obs(self._kind)
        obs = np.ndarray(self._shape, self._dtype, data)
        self._progress = progress
        info = {"t": t, "outcome": status, "progress": progress, "cross_track": cross_track}
        return obs, info

    def step(self, action):
        sim = self._sim
        if sim is None:
            raise RuntimeError("step() before reset()")
        # The action is checked (shape (2,), finite; ValueError), clipped to [-1, 1] and scaled
        # in Rust: in Python that costs more than the simulation's tick on the kinematic plant.
        data, progress, cross_track, t, status, running = sim._env_step(action, self._kind)
        reward = (progress - self._progress) - self.cross_track_weight * abs(
            cross_track
        ) * self._dt
        self._progress = progress
        terminated = status in TERMINAL_OUTCOMES
        info = {"t": t, "outcome": status, "progress": progress, "cross_track": cross_track}
        # A fresh array each step, on the bytearray the step made (no copy).
        obs = np.ndarray(self._shape, self._dtype, data)
        return obs, reward, terminated, not (running or terminated), info

    def render(self):
        """``rgb_array``: the video frame of now (``uint8`` RGB, (H, W, 3)), as
        ``pixytrack run``'s video shows it: the overview with the camera views in a strip
        under it. None without a render mode."""
        if self.render_mode is None or self._sim is None:
            return None
        return self._sim.render()

    def close(self):
        self._sim = None

