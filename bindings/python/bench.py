"""The binding's overhead per step (a benchmark, not a test): python bindings/python/bench.py

On the kinematic plant with geometric sensing (paper-fig5, started on the circle so that the
run never ends early), it times, each best of --repeat runs of --ticks control ticks:

- the simulation's own tick: ``pixytrack bench`` on the same scenario (wall time per control
  tick of a whole run with the SMC, no files), when the CLI is built (--cli);
- ``Simulation.step()`` (the SMC acts) and ``Simulation.step(wheels=...)``, which return the
  observation dict with the per-camera features;
- the ``features`` Gymnasium environment's ``env.step`` (steps per second);

and prints the overhead of each over the tick, in microseconds. ``--images`` adds the
``images`` environment on camera sensing against the simulation's step there (and
``pixytrack bench``).
"""

import argparse
import json
import os
import pathlib
import subprocess
import time

import numpy as np

import pixytrack

ON_CIRCLE = {
    "plant.model": "kinematic",
    "sensors.model": "geometric",
    "robot.start.x": 2.0,
    "robot.start.y": 1.0,
    "robot.start.theta_deg": 0.0,
}

# Wheel speeds (left, right) that drive the R = 1 m circle at w = 1 rad/s: (R -+ b) w / r.
ON_CIRCLE_WHEELS = ((1.0 - 0.365) / 0.047, (1.0 + 0.365) / 0.047)


def best(f, repeat):
    return min(f() for _ in range(repeat))


def per_tick(sc, ticks, step):
    sim = pixytrack.Simulation(sc)
    t = time.perf_counter()
    for _ in range(ticks):
        step(sim)
    return (time.perf_counter() - t) / ticks


def cli_tick(cli, overrides, repeat):
    if not cli.exists():
        return None
    args = [str(cli), "bench", "paper-fig5", "--json", "--repeat", str(repeat)]
    for k, v in overrides.items():
        args += ["--set", f"{k}={v}"]
    d = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
    return d["wall_s"] / d["ticks"]


def env_steps_per_s(overrides, observation, ticks, repeat):
    import gymnasium as gym

    env = gym.make(
        "pixytrack/LineFollow-v0", scenario="paper-fig5", observation=observation, set=overrides
    )
    a = np.array(ON_CIRCLE_WHEELS, dtype=np.float32) / env.unwrapped.scenario.max_wheel_speed

    def once():
        env.reset(seed=0)
        t = time.perf_counter()
        for _ in range(ticks):
            env.step(a)
        return (time.perf_counter() - t) / ticks

    return 1.0 / best(once, repeat)


def main():
    root = pathlib.Path(__file__).resolve().parents[2]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=18000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--cli", type=pathlib.Path, default=target / "release" / "pixytrack")
    p.add_argument("--images", action="store_true")
    a = p.parse_args()

    duration = (a.ticks + 1) / 60.0
    overrides = dict(ON_CIRCLE, duration=duration)
    sc = pixytrack.Scenario.load("paper-fig5", set=overrides)
    us = 1e6
    lib = cli_tick(a.cli, overrides, a.repeat)
    smc = best(lambda: per_tick(sc, a.ticks, lambda s: s.step()), a.repeat)
    w = ON_CIRCLE_WHEELS
    wheels = best(lambda: per_tick(sc, a.ticks, lambda s: s.step(wheels=w)), a.repeat)
    fps = env_steps_per_s(overrides, "features", a.ticks, a.repeat)
    print(f"kinematic plant, geometric sensing, {a.ticks} ticks, best of {a.repeat}")
    if lib is None:
        print(f"  (no {a.cli}: the simulation's own tick is not measured)")
    else:
        print(f"  the simulation's own tick (pixytrack bench): {lib * us:7.2f} us")
    for name, t in [("Simulation.step()", smc), ("Simulation.step(wheels)", wheels)]:
        extra = "" if lib is None else f"  overhead {(t - lib) * us:6.2f} us"
        print(f"  {name:<38} {t * us:7.2f} us{extra}")
    extra = "" if lib is None else f"  overhead {(1 / fps - lib) * us:6.2f} us"
    print(f"  {'features env.step':<38} {1 / fps * us:7.2f} us"
          f"  ({fps:,.0f} steps/s){extra}")
    if a.images:
        cam = {"plant.model": "kinematic", "duration": 10.0}
        lib = cli_tick(a.cli, dict(cam, duration=2.0), 1)
        sc = pixytrack.Scenario.load("paper-fig5", set=cam)
        bare = best(lambda: per_tick(sc, 60, lambda s: s.step(observe=False)), 2)
        fps = env_steps_per_s(cam, "images", 60, 2)
        print("camera sensing (paper-fig5, pixy2 camera, kinematic plant), a tick:")
        if lib is not None:
            print(f"  pixytrack bench (2 s run, set-up included) {lib * 1e3:7.2f} ms")
        print(f"  Simulation.step(observe=False)             {bare * 1e3:7.2f} ms")
        print(f"  images env.step                            {1e3 / fps:7.2f} ms"
              f"  ({(1 / fps / bare - 1) * 100:+.1f} %)")

if __name__ == "__main__":
    main()
