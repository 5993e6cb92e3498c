"""Steps per second of the NBV environment (leafnbv/PlantNBV-v0), offline and flown.

Run: ``.venv/bin/python benchmarks/bench_gym.py [--seconds 20] [--flown-steps 3] [--no-flown]``.
Prints figures; asserts nothing.  Offline: the first reset of a plant (preparing it: generation and
visibility, unless the visibility cache has it), then uniformly random masked actions on the paper's
B9 at B1 for ``--seconds``, reported cold (the first 2,000 steps, the per-leaf memo empty) and over
the whole run, plus the same with the greedy CIG chooser (the steps a trained policy would take
repeat more than random ones do).  Flown: seconds per step (take-off and capture included in the
reset) for ``--flown-steps`` steps of the demo mission's settings, then three more resets on the same
plant.  Target (issue 27): >= 1,000 offline steps/s after the first reset.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from leafnbv.scenarios.gym.env import PlantNBVEnv


def offline(seconds: float, chooser: str) -> None:
    env = PlantNBVEnv(scenario={"plants": {"cultivars": ["B"], "stages": [9]}}, budget="B1")
    t = time.perf_counter()
    env.reset(seed=0)
    first = time.perf_counter() - t
    rng = np.random.default_rng(0)
    steps, episodes, cold = 0, 0, None
    t = time.perf_counter()
    while time.perf_counter() - t < seconds:
        _, info = env.reset(seed=episodes)
        episodes += 1
        done = False
        while not done:
            mask = info["action_mask"]
            if chooser == "random":
                a = int(rng.choice(np.flatnonzero(mask)))
            else:  # greedy on the CIG feature
                a = int(np.argmax(np.where(mask, env.episode.features.cig, -np.inf)))
            _, _, done, _, info = env.step(a)
            steps += 1
            if steps == 2000:
                cold = 2000 / (time.perf_counter() - t)
    total = steps / (time.perf_counter() - t)
    print(f"offline B9 B1 {chooser:6s}: first reset {first:6.2f} s; {steps} steps in {episodes} episodes; "
          f"{total:7.0f} steps/s overall, {cold or float('nan'):7.0f} steps/s over the first 2000")


def flown(n: int) -> None:
    env = PlantNBVEnv(fidelity="flown", scenario={"plants": {"cultivars": ["B"], "stages": [2]}}, budget="B1")
    try:
        t = time.perf_counter()
        obs, info = env.reset(seed=0)
        first = time.perf_counter() - t
        times = []
        for _ in range(n):
            if not info["action_mask"].any():
                break
            cig = obs[:-3].reshape(env.n_views, -1)[:, 1]  # the CIG feature: greedy CIG
            a = int(np.argmax(np.where(info["action_mask"], cig, -np.inf)))
            t = time.perf_counter()
            obs, _, done, _, info = env.step(a)
            times.append(time.perf_counter() - t)
            if done:
                break
        resets = []
        for k in range(3):  # the same plant again: its world and its mission's set-up are kept
            t = time.perf_counter()
            env.reset(seed=k + 1)
            resets.append(time.perf_counter() - t)
        print(f"flown B2 B1: reset (world, take-off, s1 capture) {first:6.1f} s; {len(times)} steps, "
              f"{np.mean(times):6.2f} s/step ({1 / np.mean(times):.2f} steps/s); next resets on the same plant "
              f"{np.mean(resets):.2f} s (of 3)")
    finally:
        env.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--flown-steps", type=int, default=3)
    ap.add_argument("--no-flown", action="store_true")
    a = ap.parse_args()
    offline(a.seconds, "random")
    offline(a.seconds, "greedy")
    if not a.no_flown:
        flown(a.flown_steps)


if __name__ == "__main__":
    main()
