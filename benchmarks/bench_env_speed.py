"""Control steps per second of each gym-grasp task: one env, and a vector of 4 (sync and async).

    python benchmarks/bench_env_speed.py [--steps 600] [--tasks OpenDrawer-v0 ...]

Random actions (seeded), no rendering. The real-time factor is simulated time over wall time
(one control step is 1/30 s). Goals (issue 3): >= 1000 steps/s on one core for every task but
PourCup, >= 200 for PourCup. Measure on a quiet machine: other processes on the same cores
lower the numbers. The last line prints the ratio of the slowest task's rate to its goal.
"""

from __future__ import annotations

import argparse
import time

import gym_grasp
import gymnasium as gym
import numpy as np
from gym_grasp.base import CONTROL_DT

GOALS = {task: (200.0 if task == "PourCup-v0" else 1000.0) for task in gym_grasp.TASKS}


def single_rate(task: str, steps: int) -> float:
    env = gym_grasp.make_raw(task)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 11))
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def vector_rate(task: str, steps: int, n: int, asynchronous: bool) -> float:
    fns = [lambda: gym.make(f"gym_grasp/{task}") for _ in range(n)]
    vec = gym.vector.AsyncVectorEnv(fns) if asynchronous else gym.vector.SyncVectorEnv(fns)
    rng = np.random.default_rng(0)
    vec.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps // n):
        vec.step(rng.uniform(-1, 1, (n, 11)))
    rate = (steps // n) * n / (time.perf_counter() - start)
    vec.close()
    return rate


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=600, help="control steps per measurement")
    p.add_argument("--tasks", nargs="*", default=sorted(gym_grasp.TASKS), choices=sorted(gym_grasp.TASKS))
    p.add_argument("--no-async", action="store_true", help="skip the async vector (subprocesses)")
    args = p.parse_args(argv)
    header = f"{'task':<16}{'1 env':>10}{'RTF':>8}{'4 sync':>10}{'4 async':>10}{'goal':>8}"
    print(header)
    print("-" * len(header))
    ratios = []
    for task in args.tasks:
        one = single_rate(task, args.steps)
        sync = vector_rate(task, args.steps, 4, asynchronous=False)
        asy = float("nan") if args.no_async else vector_rate(task, args.steps, 4, asynchronous=True)
        ratios.append((one / GOALS[task], task))
        print(f"{task:<16}{one:>10.0f}{one * CONTROL_DT:>8.1f}{sync:>10.0f}{asy:>10.0f}{GOALS[task]:>8.0f}")
    worst, task = min(ratios)
    print(f"slowest task relative to its goal (1 env steps/s / goal): {worst:.2f} ({task})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
