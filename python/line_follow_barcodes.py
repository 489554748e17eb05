#!/usr/bin/env python3
"""Line following with one Pixy2 where floor barcodes pick the turn at the next intersection.

The line follower of `line_follow.py` (the same PID on the main vector's head), plus the
Pixy2 demos' use of barcodes: each barcode the main features report (each code once, when it
becomes valid) is looked up in a table of turns, and a known code calls
`line_set_next_turn(angle)`, so the camera's line program follows the branch nearest that
angle at the next intersection (then falls back to its default turn, straight ahead).

    code 1 -> turn left  (+90 deg)
    code 5 -> turn right (-90 deg)
    code 3 -> straight   (0 deg)

Angles are the Pixy2's: degrees, 0 straight ahead, positive to the left. Other codes are
ignored. As `line_follow.py`, it imports only `pixy` and `motors`.

    python3 line_follow_barcodes.py [--kp 0.2] [--ki 0.01] [--kd 0.002] [--speed 1.0]
                                    [--intersection-speed 0.5]
"""

import argparse
import sys

import motors
import pixy
from pixy import *  # noqa: F401,F403  (as the Pi demos import it)

# Barcode value -> next turn angle, degrees (positive left).
TURNS = {1: 90, 5: -90, 3: 0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kp", type=float, default=0.2)
    ap.add_argument("--ki", type=float, default=0.01)
    ap.add_argument("--kd", type=float, default=0.002)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--intersection-speed", type=float, default=0.5)
    args = ap.parse_args()

    if pixy.init() < 0:
        print("line_follow_barcodes: no Pixy2", file=sys.stderr)
        return 1
    pixy.change_prog("line")
    x_center = pixy.get_frame_width() // 2
    r, b, dt = motors.WHEEL_RADIUS, motors.HALF_TRACK, motors.PERIOD

    vectors = VectorArray(1)
    barcodes = BarcodeArray(1)
    integral, last_error = 0.0, None
    while True:
        pixy.line_get_main_features()
        if pixy.line_get_barcodes(1, barcodes) > 0:
            code = barcodes[0].m_code
            if code in TURNS:
                pixy.line_set_next_turn(TURNS[code])
                print("line_follow_barcodes: t = %.3f s: barcode %d: next turn %d deg"
                      % (motors.time(), code, TURNS[code]), file=sys.stderr)
            else:
                print("line_follow_barcodes: t = %.3f s: barcode %d: no turn for it"
                      % (motors.time(), code), file=sys.stderr)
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
