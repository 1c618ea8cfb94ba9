"""Speed of the vector env: world steps per second of N worlds in one process, and in 2 processes, against one env.

Prints one table (medians over repeats, all measured in this run) for
``mof_env/Navigation-v0`` with lidar + detector (10 moving obstacles, as
``bench_env.py``), each row's world steps/s and its ratio to its reference:

- one env (``gym.make``), stepped alone through the same episodes (the first
  ``--baseline-worlds`` worlds' seeds, as many steps each): the baseline;
- the vector env, ``--worlds`` worlds in one process (target: 5x the baseline);
- 2 processes, each stepping a vector env of ``--worlds / 2`` worlds at the
  same time (target: 1.8x the one-process vector env; needs 2 free cores).

Every world plays its own seed's episode from its start, after the same
warm-up steps, so each row does the same work per world step.

Run: ``python benchmarks/bench_vector_env.py [--worlds 64] [--steps 20] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

import mof_env  # noqa: F401  (registers the ids)

ENV_ID = "mof_env/Navigation-v0"
BASE: dict[str, Any] = {"scenario_params": {"n_obstacles": 10}, "terminate_on_collision": False, "time_limit": 3600.0}
ACTION = np.array([0.6, 0.3], dtype=np.float32)
WARM_UP = 3
"""Steps before the clock starts (compiled loops load, the detector's banks fill)."""


def single(worlds: int, steps: int) -> float:
    """World steps/s of one env stepped alone through the first ``steps`` steps of the vector env's first
    ``worlds`` worlds' episodes (the same work: the same seeds, so the same episodes)."""
    seconds = 0.0
    for seed in range(worlds):
        env = gym.make(ENV_ID, info="compact", **BASE)
        env.reset(seed=seed)
        for _ in range(WARM_UP):
            env.step(ACTION)
        start = time.perf_counter()
        for _ in range(steps):
            env.step(ACTION)
        seconds += time.perf_counter() - start
    return worlds * steps / seconds


def vector(worlds: int, steps: int, seed: int = 0) -> tuple[float, float]:
    """World steps/s of a vector env of ``worlds`` worlds, and the seconds its ``steps`` steps took."""
    envs = gym.make_vec(ENV_ID, num_envs=worlds, vectorization_mode="vector_entry_point", **BASE)
    envs.reset(seed=seed)
    actions = np.tile(ACTION, (worlds, 1))
    for _ in range(WARM_UP):
        envs.step(actions)
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(actions)
    seconds = time.perf_counter() - start
    envs.close()
    return worlds * steps / seconds, seconds


def _process(worlds: int, steps: int, seed: int, ready: Any, go: Any, out: Any) -> None:
    envs = gym.make_vec(ENV_ID, num_envs=worlds, vectorization_mode="vector_entry_point", **BASE)
    envs.reset(seed=seed)
    actions = np.tile(ACTION, (worlds, 1))
    for _ in range(WARM_UP):
        envs.step(actions)
    ready.release()
    go.wait()
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(actions)
    out.put((start, time.perf_counter()))


def two_processes(worlds: int, steps: int) -> float:
    """World steps/s of 2 spawned processes stepping ``worlds / 2`` worlds each, from a common start."""
    context = multiprocessing.get_context("spawn")
    ready, go, out = context.Semaphore(0), context.Event(), context.Queue()
    half = worlds // 2
    processes = [context.Process(target=_process, args=(half, steps, 1000 * k, ready, go, out)) for k in range(2)]
    for p in processes:
        p.start()
    for _ in processes:
        ready.acquire()
    go.set()
    spans = [out.get() for _ in processes]
    for p in processes:
        p.join()
    wall = max(end for _, end in spans) - min(start for start, _ in spans)
    return 2 * half * steps / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=64, help="worlds of the vector env (even)")
    parser.add_argument("--steps", type=int, default=20, help="steps per world and repeat")
    parser.add_argument("--baseline-worlds", type=int, default=16, help="worlds whose episodes the baseline plays")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.worlds < 2 or args.worlds % 2:
        parser.error("--worlds must be an even number >= 2")
    world_steps = args.worlds * args.steps
    one = statistics.median(single(min(args.baseline_worlds, args.worlds), args.steps) for _ in range(args.repeats))
    batch = statistics.median(vector(args.worlds, args.steps)[0] for _ in range(args.repeats))
    pair = statistics.median(two_processes(args.worlds, args.steps) for _ in range(args.repeats))
    print(f"{ENV_ID}, lidar + detector, 10 moving obstacles; {world_steps} world steps per run, "
          f"median of {args.repeats}; {multiprocessing.cpu_count()} CPUs")
    print("| setup | world steps/s | ratio | to | target |\n|---|---|---|---|---|")
    print(f"| one env (baseline) | {one:.0f} | 1.00 | baseline | - |")
    print(f"| vector env, {args.worlds} worlds, 1 process | {batch:.0f} | {batch / one:.2f} | baseline | 5 |")
    print(f"| vector env, 2 processes x {args.worlds // 2} worlds | {pair:.0f} | {pair / batch:.2f} | "
          f"1 process | 1.8 |")


if __name__ == "__main__":
    main()
