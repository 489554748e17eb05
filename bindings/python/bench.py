"""The binding's overhead per step (a benchmark, not a test): python bindings/python/bench.py

On the kinematic plant with geometric sensing (paper-fig5, started on the circle so that the
run never ends early) it times, in turns and each the best of --repeat runs of --ticks
control ticks:

- the simulation's own tick, in this process: ``Simulation._tick_loop`` runs the same ticks
  as ``step`` (``Simulation.tick`` and ``advance`` of the library) in one Rust loop, with
  no Python between them; and ``pixytrack bench`` on the same scenario (a whole run with the
  SMC, no files), when the CLI is built (--cli);
- ``Simulation.step(wheels, observe=False)``, ``Simulation.step(wheels)`` (the observation,
  its camera features not read), the same with ``obs["cameras"]`` read, and
  ``Simulation.step()`` (the SMC acts; against the loop with the SMC);
- the ``features`` Gymnasium environment's ``env.step`` (steps per second);

and prints the overhead of each over the tick, in microseconds. ``--images`` adds camera
sensing (the pixy2 and the ideal camera): the ``images`` environment's ``env.step`` against
the simulation's own tick there and ``pixytrack bench``.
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


def python_loop(sc, ticks, step):
    """Seconds per tick of `step(sim)` called `ticks` times from Python."""
    sim = pixytrack.Simulation(sc)
    t = time.perf_counter()
    for _ in range(ticks):
        step(sim)
    return (time.perf_counter() - t) / ticks


def rust_loop(sc, ticks, wheels):
    """Seconds per tick of the same ticks run in one Rust loop (the simulation's own)."""
    sim = pixytrack.Simulation(sc)
    n, s = sim._tick_loop(ticks, wheels)
    assert n == ticks, (n, ticks)
    return s / n


def env_loop(overrides, observation, ticks):
    import gymnasium as gym

    env = gym.make(
        "pixytrack/LineFollow-v0", scenario="paper-fig5", observation=observation, set=overrides
    )
    a = np.array(ON_CIRCLE_WHEELS, dtype=np.float32) / env.unwrapped.scenario.max_wheel_speed
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(ticks):
        env.step(a)
    return (time.perf_counter() - t) / ticks


def cli_tick(cli, overrides, repeat):
    """`pixytrack bench`'s wall time per control tick (a whole run, set-up included)."""
    if not cli.exists():
        return None
    args = [str(cli), "bench", "paper-fig5", "--json", "--repeat", str(repeat)]
    for k, v in overrides.items():
        args += ["--set", f"{k}={v}"]
    d = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
    return d["wall_s"] / d["ticks"]


def best_in_turns(cases, repeat):
    """Each case's best time, the cases run in turns (so that a change of the machine's load
    falls on all of them)."""
    best = {name: float("inf") for name in cases}
    for _ in range(repeat):
        for name, f in cases.items():
            best[name] = min(best[name], f())
    return best


def main():
    root = pathlib.Path(__file__).resolve().parents[2]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=18000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--cli", type=pathlib.Path, default=target / "release" / "pixytrack")
    p.add_argument("--images", action="store_true")
    a = p.parse_args()

    n = a.ticks
    overrides = dict(ON_CIRCLE, duration=(n + 1) / 60.0)
    sc = pixytrack.Scenario.load("paper-fig5", set=overrides)
    w = ON_CIRCLE_WHEELS
    us = 1e6
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    cases = {
        "tick": lambda: rust_loop(sc, n, w),
        "tick (SMC)": lambda: rust_loop(sc, n, None),
        "step(wheels, observe=False)": lambda: python_loop(
            sc, n, lambda s: s.step(wheels=w, observe=False)
        ),
        "step(wheels)": lambda: python_loop(sc, n, lambda s: s.step(wheels=w)),
        'step(wheels)["cameras"]': lambda: python_loop(
            sc, n, lambda s: s.step(wheels=w)["cameras"]
        ),
        "step()": lambda: python_loop(sc, n, lambda s: s.step()),
        "features env.step": lambda: env_loop(overrides, "features", n),
    }
    t = best_in_turns(cases, a.repeat)
    lib = cli_tick(a.cli, overrides, a.repeat)
    print(f"kinematic plant, geometric sensing, {n} ticks, best of {a.repeat}")
    print(f"  the simulation's own tick, in process (wheels)  {t['tick'] * us:7.2f} us")
    print(f"  the simulation's own tick, in process (SMC)     {t['tick (SMC)'] * us:7.2f} us")
    if lib is None:
        print(f"  (no {a.cli}: pixytrack bench is not run)")
    else:
        print(f"  pixytrack bench (SMC, whole run)                {lib * us:7.2f} us")
    for name in ["step(wheels, observe=False)", "step(wheels)", 'step(wheels)["cameras"]',
                 "step()", "features env.step"]:
        base = t["tick (SMC)"] if name == "step()" else t["tick"]
        rate = f"  ({1 / t[name]:,.0f} steps/s)" if name == "features env.step" else ""
        print(f"  {name:<32} {t[name] * us:7.2f} us  overhead {(t[name] - base) * us:5.2f} us"
              f"{rate}")
    if a.images:
        for model in ["pixy2", "ideal"]:
            cam = {"plant.model": "kinematic", "sensors.model": "camera",
                   "sensors.camera.model": model}
            ticks = 60
            cam_sc = pixytrack.Scenario.load("paper-fig5", set=dict(cam, duration=10.0))
            t = best_in_turns({
                "tick": lambda: rust_loop(cam_sc, ticks, None),
                "images env.step": lambda: env_loop(dict(cam, duration=10.0), "images", ticks),
            }, 3)
            lib = cli_tick(a.cli, dict(cam, duration=(ticks + 1) / 60.0), 3)
            print(f"camera sensing ({model} camera, kinematic plant), {ticks} ticks, best of 3:")
            if lib is not None:
                print(f"  pixytrack bench (whole run, set-up included) {lib * 1e3:7.2f} ms")
            print(f"  the simulation's own tick, in process (SMC)  {t['tick'] * 1e3:7.2f} ms")
            print(f"  images env.step                              {t['images env.step'] * 1e3:7.2f}"
                  f" ms  ({(t['images env.step'] / t['tick'] - 1) * 100:+.1f} % over the tick"
                  + ("" if lib is None else
                     f", {(t['images env.step'] / lib - 1) * 100:+.1f} % over pixytrack bench")
                  + ")")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
