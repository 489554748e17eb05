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


class Clock:
    """Wall time and CPU time (of this process: its threads, the renderer's included) of a
    stretch of work, per tick. On a loaded machine the CPU time varies less than the wall
    time: it leaves out the time the process waited for a core."""

    def __init__(self, ticks):
        self.ticks = ticks

    def __enter__(self):
        self.w, self.c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.per_tick = ((time.perf_counter() - self.w) / self.ticks,
                         (time.process_time() - self.c) / self.ticks)


def python_loop(sc, ticks, step):
    """(wall, cpu) seconds per tick of `step(sim)` called `ticks` times from Python."""
    sim = pixytrack.Simulation(sc)
    with Clock(ticks) as c:
        for _ in range(ticks):
            step(sim)
    return c.per_tick


def rust_loop(sc, ticks, wheels):
    """(wall, cpu) seconds per tick of the same ticks run in one Rust loop (the simulation's
    own: `Simulation.tick` and `advance`, as `step` runs them)."""
    sim = pixytrack.Simulation(sc)
    with Clock(ticks) as c:
        n, _ = sim._tick_loop(ticks, wheels)
    assert n == ticks, (n, ticks)
    return c.per_tick


def env_loop(overrides, observation, ticks):
    import gymnasium as gym

    env = gym.make(
        "pixytrack/LineFollow-v0", scenario="paper-fig5", observation=observation, set=overrides
    )
    a = np.array(ON_CIRCLE_WHEELS, dtype=np.float32) / env.unwrapped.scenario.max_wheel_speed
    env.reset(seed=0)
    with Clock(ticks) as c:
        for _ in range(ticks):
            env.step(a)
    return c.per_tick


def cli_tick(cli, overrides, repeat):
    """`pixytrack bench`'s wall time per control tick (a whole run, set-up included)."""
    if not cli.exists():
        return None
    args = [str(cli), "bench", "paper-fig5", "--json", "--repeat", str(repeat)]
    for k, v in overrides.items():
        args += ["--set", f"{k}={v}"]
    d = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
    return d["wall_s"] / d["ticks"]


def images(a, model, seconds=3.0, repeat=3):
    """Camera sensing: the `images` environment driven by the wheel commands the SMC gave in a
    CLI run of the same scenario (the same path, so the same pictures to render and read),
    against the SMC's own ticks in this process and `pixytrack bench`."""
    import csv
    import tempfile

    import gymnasium as gym

    cam = {"plant.model": "kinematic", "sensors.model": "camera",
           "sensors.camera.model": model, "duration": seconds}
    sc = pixytrack.Scenario.load("paper-fig5", set=cam)
    if not a.cli.exists():
        print(f"camera sensing: no {a.cli}, not measured")
        return
    with tempfile.TemporaryDirectory() as tmp:
        args = [str(a.cli), "run", "paper-fig5", "--out", tmp, "--no-video", "--no-plots", "-q"]
        for k, v in cam.items():
            args += ["--set", f"{k}={v}"]
        subprocess.run(args, check=True, capture_output=True)
        with open(pathlib.Path(tmp) / "log.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    m = sc.max_wheel_speed
    actions = [np.array([float(r["w_left"]) / m, float(r["w_right"]) / m]) for r in rows[:-1]]
    ticks = len(actions)
    env = gym.make("pixytrack/LineFollow-v0", scenario=sc, observation="images")

    def env_step():
        env.reset(seed=sc.seed)
        with Clock(ticks) as c:
            for x in actions:
                env.step(x)
        return c.per_tick

    def bench():
        args = [str(a.cli), "bench", "paper-fig5", "--json", "--repeat", "1"]
        for k, v in cam.items():
            args += ["--set", f"{k}={v}"]
        d = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
        # The run's loop without its set-up: what the stages measure.
        stages = sum(s["total_s"] for s in d["stages"] if s["stage"] in
                     ("physics", "sensing", "control (SMC)"))
        return d["wall_s"] / d["ticks"], stages / d["ticks"]

    t = best_in_turns({"tick": lambda: rust_loop(sc, ticks, None), "images env.step": env_step,
                       "bench": bench}, repeat)
    env.close()
    (tw, tc), (sw, sc_), (wall, stages) = t["tick"], t["images env.step"], t["bench"]
    ms = 1e3
    print(f"camera sensing ({model} camera, kinematic plant), {ticks} ticks, best of {repeat}"
          " (wall; CPU of all threads):")
    print(f"  pixytrack bench, wall per tick: {wall * ms:6.2f} ms (set-up included),"
          f" {stages * ms:6.2f} ms (its stages: physics, sensing, control)")
    print(f"  the SMC's ticks in process (_tick_loop)  {tw * ms:6.2f} ms; {tc * ms:6.2f} ms")
    print(f"  images env.step (the SMC's commands)     {sw * ms:6.2f} ms; {sc_ * ms:6.2f} ms"
          f"  ({(sw / tw - 1) * 100:+.1f} %; {(sc_ / tc - 1) * 100:+.1f} % over the ticks,"
          f" wall {(sw / stages - 1) * 100:+.1f} % over bench's stages)")


def best_in_turns(cases, repeat):
    """Each case's best time, the cases run in turns (so that a change of the machine's load
    falls on all of them)."""
    best = {}
    for _ in range(repeat):
        for name, f in cases.items():
            x = f()
            best[name] = x if name not in best else tuple(map(min, best[name], x))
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
    print(f"kinematic plant, geometric sensing, {n} ticks, best of {a.repeat} (wall; CPU)")
    tw, tc = t["tick"]
    sw, scpu = t["tick (SMC)"]
    print(f"  the simulation's own tick, in process (wheels)  {tw * us:5.2f} us; {tc * us:5.2f} us")
    print(f"  the simulation's own tick, in process (SMC)     {sw * us:5.2f} us; {scpu * us:5.2f} us")
    if lib is None:
        print(f"  (no {a.cli}: pixytrack bench is not run)")
    else:
        print(f"  pixytrack bench (SMC, whole run), wall          {lib * us:5.2f} us")
    for name in ["step(wheels, observe=False)", "step(wheels)", 'step(wheels)["cameras"]',
                 "step()", "features env.step"]:
        bw, bc = t["tick (SMC)"] if name == "step()" else t["tick"]
        w, c = t[name]
        rate = f"  ({1 / w:,.0f}; {1 / c:,.0f} steps/s)" if name == "features env.step" else ""
        print(f"  {name:<29} {w * us:5.2f} us; {c * us:5.2f} us"
              f"  overhead {(w - bw) * us:5.2f} us; {(c - bc) * us:5.2f} us{rate}")
    if a.images:
        for model in ["pixy2", "ideal"]:
            images(a, model)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
