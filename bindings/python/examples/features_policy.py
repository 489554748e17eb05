"""A hand-written policy on the `features` observation of pixytrack/LineFollow-v0: at a fixed
speed, steer so that the front camera's main vector stays in the middle of its image and
parallel to its columns.
--fast: kinematic plant and ideal sensing; --set key=value: more overrides."""
import argparse

import gymnasium as gym
import numpy as np

import pixytrack  # noqa: F401  (registers the environment)

p = argparse.ArgumentParser(description=__doc__)
p.add_argument("--fast", action="store_true")
p.add_argument("--set", action="append", default=[])
a = p.parse_args()
sets = (["plant.model=kinematic", "sensors.model=geometric"] if a.fast else []) + a.set
env = gym.make("pixytrack/LineFollow-v0", scenario="paper-fig5", observation="features",
               set=sets)
obs, info = env.reset(seed=0)
speed, k_offset, k_angle = 0.35, 2.0, 0.5  # wheel speeds as fractions of the maximum
total, steps, done, turn = 0.0, 0, False, 0.0
while not done:
    valid, x0, y0, x1, y1 = obs[0]  # the front camera: tail (x0, y0), head (x1, y1)
    # Image x grows to the robot's right: a line right of the middle, or leaning right,
    # asks for a right turn (left wheel faster). Without a vector, keep the last turn.
    if valid:
        turn = k_offset * (0.5 * (x0 + x1) - 0.5) + k_angle * (x1 - x0)
    action = np.clip([speed + turn, speed - turn], -1, 1).astype(np.float32)
    obs, reward, terminated, truncated, info = env.step(action)
    total, steps, done = total + reward, steps + 1, terminated or truncated
print(f"{steps} steps, return {total:.3f}, outcome {info['outcome']}, "
      f"progress {info['progress']:.2f} m, final cross-track {info['cross_track']:+.3f} m")
