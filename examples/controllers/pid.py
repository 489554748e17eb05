#!/usr/bin/env python3
"""The one-Pixy2 PID line follower as an external pixytrack controller.

Standard library only. It speaks pixytrack's controller protocol, version 1 (one JSON object
per line on stdin and stdout; see the book, docs/src/controllers.md), and does what the
built-in `kind = "pid"` does, with the same arithmetic in the same order, so that with the
same gains both runs write the same log.csv:

    error  = head x of the main vector - 39     (cells; 79 // 2, as frameWidth / 2)
    w      = -(kp * error + ki * integral + kd * derivative)      (rad/s)
    v      = speed, or intersection_speed while the vector's intersection flag is set
    wheels = v / r + b * w / r (right), v / r - b * w / r (left)   (eq (11), rad/s)

A vector pointing down the image is reversed on the camera (reverse_vector) and used
reversed at once; with no vector the robot stops.

    python3 pid.py [--kp 0.2] [--ki 0.01] [--kd 0.002] [--speed 1.0]
                   [--intersection-speed 0.5] [--sensor 2]
"""

import argparse
import json
import sys

FLAG_INTERSECTION_PRESENT = 0x04


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kp", type=float, default=0.2)
    ap.add_argument("--ki", type=float, default=0.01)
    ap.add_argument("--kd", type=float, default=0.002)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--intersection-speed", type=float, default=0.5)
    ap.add_argument("--sensor", type=int, default=2, choices=[1, 2, 3])
    args = ap.parse_args()
    cam = args.sensor - 1

    hello = json.loads(sys.stdin.readline())
    if hello.get("type") != "hello" or hello.get("version") != 1:
        print("expected a version 1 hello, got %r" % hello, file=sys.stderr)
        return 2
    r, b = hello["wheel_radius"], hello["half_track"]
    dt = 1.0 / hello["rate"]
    x_center = hello["frame"][0] // 2
    integral, last_error = 0.0, None
    print("pid: kp %g ki %g kd %g speed %g on camera %d"
          % (args.kp, args.ki, args.kd, args.speed, args.sensor), file=sys.stderr)

    for line in sys.stdin:
        msg = json.loads(line)
        if msg["type"] == "end":
            print("pid: run ended: %s" % msg["outcome"], file=sys.stderr)
            break
        cameras = msg["cameras"] or [None, None, None]
        v = cameras[cam]["main"] if cameras[cam] else None
        if v is None:
            reply = {"w_left": 0.0, "w_right": 0.0,
                     "log": {"pid_error": None, "pid_w": None}}
        else:
            calls = [{}, {}, {}]
            x0, y0, x1, y1 = v["x0"], v["y0"], v["x1"], v["y1"]
            if y0 < y1:
                x0, y0, x1, y1 = x1, y1, x0, y0
                calls[cam] = {"reverse_vector": True}
            e = float(x1 - x_center)
            integral += e * dt
            d = (e - last_error) / dt if last_error is not None else 0.0
            last_error = e
            w = -(args.kp * e + args.ki * integral + args.kd * d)
            if v["flags"] & FLAG_INTERSECTION_PRESENT:
                speed = args.intersection_speed
            else:
                speed = args.speed
            reply = {
                "w_right": speed / r + b * w / r,
                "w_left": speed / r - b * w / r,
                "pixy": calls,
                "log": {"pid_error": e, "pid_w": w},
            }
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
