"""pixytrack in process: load scenarios, step the simulation, read the Pixy2 cameras as numpy
arrays, run whole scenarios, and train on it with Gymnasium (``pixytrack/LineFollow-v0``).

Everything is computed by the simulator library the ``pixytrack`` command line is built from;
this package only converts.

- ``Scenario.load(name_or_path, set={...})``: a file or built-in scenario with the CLI's
  ``--set`` overrides (a bad key or value raises ``ValueError`` with the CLI's message).
- ``Simulation(scenario, seed=None)``: ``reset(seed=...)``, ``step(wheels=(w_left, w_right))``
  or ``step()`` (the scenario's own controller), ``images(working=False)``.
- ``run(scenario, out=None, video=False, mcap=False)``: ``(summary, log)``.
"""

from __future__ import annotations

import collections.abc
import json
import os
from typing import Any, Optional, Tuple, Union

import numpy as np


def _quiet_headless_vulkan() -> None:
    """Point ``XDG_RUNTIME_DIR`` at a private folder when it is unset or not absolute.

    Mesa's device-select Vulkan layer (an implicit layer every Vulkan instance loads) connects
    to a Wayland display while listing devices, and libwayland prints "error: XDG_RUNTIME_DIR
    is invalid or not set in the environment." per GPU context on a headless machine; only an
    environment variable turns that off. As the ``pixytrack`` command does first thing in its
    ``main``, this sets the variable once, at import, before the simulator has started any
    thread, to ``TMP/pixytrack-runtime-UID`` (created 0700, used only if it is this user's own
    0700 folder). An absolute value already set is left alone, and so is everything else; a
    program that wants the variable otherwise sets it before ``import pixytrack``.
    """
    if os.environ.get("XDG_RUNTIME_DIR", "").startswith("/") or not hasattr(os, "getuid"):
        return
    import stat
    import tempfile

    path = os.path.join(tempfile.gettempdir(), f"pixytrack-runtime-{os.getuid()}")
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return
    try:
        st = os.lstat(path)
    except OSError:
        return
    if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and st.st_mode & 0o777 == 0o700:
        os.environ["XDG_RUNTIME_DIR"] = path


_quiet_headless_vulkan()

from ._pixytrack import Observation, Scenario, __version__  # noqa: E402
from ._pixytrack import Simulation as _Simulation  # noqa: E402
from ._pixytrack import _run  # noqa: E402

__all__ = ["Observation", "Scenario", "Simulation", "run", "LOG_DTYPES", "__version__"]

# An observation is a read-only mapping (isinstance(obs, collections.abc.Mapping)).
collections.abc.Mapping.register(Observation)

#: The numpy types of ``log.csv``'s columns that are not ``float64`` (in the structured array
#: ``run`` returns): counts, flags and the estimate mode.
LOG_DTYPES = {
    "clamped": np.bool_,
    "enc_right": np.int64,
    "enc_left": np.int64,
    "sensors_valid": np.uint8,
    "estimate_mode": "U16",
    "c1_valid": np.bool_,
    "c2_valid": np.bool_,
    "c3_valid": np.bool_,
    "saturated_right": np.bool_,
    "saturated_left": np.bool_,
}


class Simulation(_Simulation):
    """One simulation of a scenario, stepped one control tick (1 / ``controller.rate`` s) at a
    time: ``Simulation(scenario, seed=None)``.

    - ``reset(seed=None)``: starts again (with ``seed``, else the last one) and returns the
      first tick's observation.
    - ``step(wheels=(w_left, w_right))``: holds that wheel command (rad/s, limited to
      ``robot.max_wheel_speed``) over one tick; ``step()`` lets the scenario's own controller
      act. Returns the next tick's observation. The GIL is released while it steps; stepping
      after the end raises ``RuntimeError`` (``done`` tells), a bad ``wheels`` ``ValueError``.
    - ``step_row(...)``: as ``step``, and the finished tick's ``log.csv`` row as a dict.
    - ``observe()``: the observation at the current tick.
    - ``images(working=False)``: the cameras' views as ``uint8`` arrays.

    An observation (``pixytrack.Observation``) is a read-only mapping, read as a dict
    (``obs["t"]``, ``dict(obs)``, ``obs.items()``, equal to a dict of the same items) or by
    attribute (``obs.t``): ``t`` (s), the true pose ``x``, ``y`` (m), ``theta`` (rad); the
    estimate ``e1``, ``e2`` (m), ``e3`` (rad), ``mode``, ``sensors_valid`` (bits); ``cameras``:
    per camera the line program's features as ``pixytrack extract --json`` prints them
    (``main``, ``vectors``, ``intersections``, ``barcodes``, ...; None for truth sensing);
    ``enc_left``, ``enc_right`` (counts), ``w_left_meas``, ``w_right_meas`` (rad/s), ``gyro``
    (rad/s), odometry ``x_odo``, ``y_odo``, ``theta_odo``; the route errors ``s`` (m along the
    route), ``cross_track`` (m, positive left), ``heading_error`` (rad), ``curvature`` (1/m),
    ``progress`` (m travelled along the route since the start); and ``outcome``: None while
    the run goes on, then how it ended (``ok``, ``left_floor``, ``lost``, ...).
    """

    def images(self, working: bool = False) -> np.ndarray:
        """The three Pixy2 views of the last camera frame (``sensors.model = "camera"``).

        ``working=False``: the 316 x 208 RGB video frames, ``uint8`` of shape (3, 208, 316, 3)
        (front, centre, rear camera). ``working=True``: the 636 x 104 working images the line
        program reads, ``uint8`` (3, 104, 636). A fresh, writable array each call: copied once
        out of the simulation, wrapped by numpy without a second copy.
        """
        data, shape = self._images(working)
        return np.ndarray(shape, np.uint8, data)

    def render(self) -> np.ndarray:
        """The video frame of now, as ``pixytrack run``'s video shows it: the overview with the
        three camera views (and the line program's features drawn on them) in a strip under
        it, and the last tick's caption; ``uint8`` RGB of shape (H, W, 3). Without camera
        sensing, the first call opens a renderer."""
        data, shape = self._render()
        return np.ndarray(shape, np.uint8, data)


def _log_array(columns, values, modes) -> np.ndarray:
    """The cells of ``log.csv`` as a structured array (one field per column, in file order)."""
    dtype = [(c, LOG_DTYPES.get(c, np.float64)) for c in columns]
    log = np.zeros(values.shape[0], dtype=dtype)
    for j, c in enumerate(columns):
        if c == "estimate_mode":
            log[c] = modes
        else:
            log[c] = values[:, j]
    return log


def run(
    scenario: Union[Scenario, str, os.PathLike],
    out: Optional[Union[str, os.PathLike]] = None,
    video: bool = False,
    mcap: bool = False,
    *,
    as_frame: bool = False,
) -> Tuple[dict, Any]:
    """Runs ``scenario`` to its end, as ``pixytrack run`` does.

    Returns ``(summary, log)``: the summary as ``summary.json`` has it (a dict) and the log as a
    numpy structured array with ``log.csv``'s columns (``as_frame=True``: a pandas DataFrame;
    needs pandas). With ``out``, the usual folder is written there (``log.csv``,
    ``summary.json``, plots; ``video.mp4`` with ``video=True``, ``run.mcap`` with
    ``mcap=True``). The GIL is released while it runs.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    summary_json, columns, values, modes = _run(
        scenario, None if out is None else os.fspath(out), video, mcap
    )
    summary = json.loads(summary_json)
    values = np.frombuffer(values, dtype=np.float64).reshape(-1, len(columns))
    log = _log_array(columns, values, modes)
    if as_frame:
        import pandas as pd

        log = pd.DataFrame(log)
    return summary, log


def _register_gymnasium() -> None:
    try:
        import gymnasium
    except ImportError:
        return
    env_id = "pixytrack/LineFollow-v0"
    if env_id not in gymnasium.registry:
        gymnasium.register(
            id=env_id,
            entry_point="pixytrack.env:LineFollowEnv",
            # Truncation comes from the scenario's own duration.
            max_episode_steps=None,
            disable_env_checker=False,
        )


_register_gymnasium()
