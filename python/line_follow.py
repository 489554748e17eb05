#!/usr/bin/env python3
"""Line following with one Pixy2, in the manner of the Pixy2 line-following demos.

A program for the Raspberry Pi `pixy` module: on the robot it imports the Pi's `pixy` and
your motor driver; against pixytrack (`kind = "pixy2"`) it imports pixytrack's `pixy.py` and
`motors.py` from this folder. Nothing else changes.

Each loop: ask for the main features (waiting for a new frame), take the main vector, and
steer its head toward the frame centre with a PID; drive slower while the vector reports an
intersection; stop while there is no vector. A vector pointing down the image is followed
reversed (its head is then its lower end).

    error  = head x - frame width // 2                  (cells)
    w      = -(kp * error + ki * integral + kd * derivative)      (rad/s)
    wheels = v / r + b * w / r (right), v / r - b * w / r (left) (rad/s)

    python3 line_follow.py [--kp 0.2] [--ki 0.01] [--kd 0.002] [--speed 1.0]
                           [--intersection-speed 0.5]
"""

import argparse
import sys

import motors
import pixy
from pixy import *  # noqa: F401,F403  (as the Pi demos import it)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kp", type=float, default=0.2)
    ap.add_argument("--ki", type=float, default=0.01)
    ap.add_argument("--kd", type=float, default=0.002)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--intersection-speed", type=float, default=0.5)
    args = ap.parse_args()

    if pixy.init() < 0:
        print("line_follow: no Pixy2", file=sys.stderr)
        return 1
    pixy.change_prog("line")
    x_center = pixy.get_frame_width() // 2
    r, b, dt = motors.WHEEL_RADIUS, motors.HALF_TRACK, motors.PERIOD
    print("line_follow: frame %d x %d, kp %g ki %g kd %g"
          % (pixy.get_frame_width(), pixy.get_frame_height(), args.kp, args.ki, args.kd),
          file=sys.stderr)

    vectors = VectorArray(1)
    integral, last_error = 0.0, None
    while True:
        pixy.line_get_main_features()
        if pixy.line_get_vectors(1, vectors) == 0:
            motors.set_wheels(0.0, 0.0)
            continue
        v = vectors[0]
        x0, y0, x1, y1 = v.m_x0, v.m_y0, v.m_x1, v.m_y1
        if y0 < y1:
            # Pointing down the image: follow it the other way.
            x0, y0, x1, y1 = x1, y1, x0, y0
        e = float(x1 - x_center)
        integral += e * dt
        d = (e - last_error) / dt if last_error is not None else 0.0
        last_error = e
        w = -(args.kp * e + args.ki * integral + args.kd * d)
        if v.m_flags & LINE_FLAG_INTERSECTION_PRESENT:
            speed = args.intersection_speed
        else:
            speed = args.speed
        motors.set_wheels(speed / r - b * w / r, speed / r + b * w / r)


if __name__ == "__main__":
    sys.exit(main())
