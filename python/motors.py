"""Wheel commands for a pixytrack `kind = "pixy2"` run (standard library only).

The robot's motor driver in the simulator: one Unix-domain socket (`PIXYTRACK_MOTORS`),
one JSON object per line. Each call is answered with the simulated time, seconds.

    motors.set_wheels(left, right)   # wheel speeds, rad/s; ends this control tick
    motors.set_speed(v, w)           # body velocity, m/s and rad/s, through eq (11)
    motors.sleep(seconds)            # wait in simulated time, wheels held
    motors.time()                    # the simulated time, s (does not end the tick)

The robot: RATE (control ticks per second, Hz), PERIOD (s), WHEEL_RADIUS (m), HALF_TRACK
(m, wheel to centre), MAX_WHEEL_SPEED (rad/s), from the environment the simulator sets.
"""

import json
import os
import socket
import sys

RATE = float(os.environ.get("PIXYTRACK_RATE", "60"))
PERIOD = 1.0 / RATE
WHEEL_RADIUS = float(os.environ.get("PIXYTRACK_WHEEL_RADIUS", "0.047"))
HALF_TRACK = float(os.environ.get("PIXYTRACK_HALF_TRACK", "0.365"))
MAX_WHEEL_SPEED = float(os.environ.get("PIXYTRACK_MAX_WHEEL_SPEED", "40"))

_sock = None
_rd = None


def _send(msg):
    global _sock, _rd
    if _sock is None:
        path = os.environ.get("PIXYTRACK_MOTORS")
        if not path:
            raise RuntimeError("motors: PIXYTRACK_MOTORS is not set (run under pixytrack)")
        _sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        _sock.connect(path)
        _rd = _sock.makefile("r")
    try:
        _sock.sendall((json.dumps(msg) + "\n").encode("ascii"))
        line = _rd.readline()
    except OSError:
        line = ""
    if not line:
        sys.stderr.write("motors: the simulator closed the link (the run has ended)\n")
        raise SystemExit(0)
    return json.loads(line)["t"]


def set_wheels(left, right):
    """Wheel speeds in rad/s (positive = forward) from now on; ends this control tick."""
    return _send({"w_left": float(left), "w_right": float(right)})


def set_speed(v, w):
    """Body velocity v (m/s) and turn rate w (rad/s, positive = left), through eq (11)."""
    r, b = WHEEL_RADIUS, HALF_TRACK
    return set_wheels(v / r - b * w / r, v / r + b * w / r)


def sleep(seconds):
    """Waits `seconds` of simulated time with the wheels held."""
    return _send({"sleep": float(seconds)})


def time():
    """The simulated time, s."""
    return _send({"time": None})
