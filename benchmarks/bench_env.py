"""Speed of the environments: env steps per second and where the time of a step goes.

Prints three tables (medians over repeats, all measured in this run):

1. one 360-beam lidar scan: this package's ray casting (the numba loop when
   numba is installed, else whole-array numpy; both paths timed) against a
   baseline of one pymunk ``segment_query_first`` per beam, in the same world;
2. env steps/s per process (control step 0.1 s, 10 moving obstacles: discs
   and boxes, clean lidar) for lidar-only and lidar + depth camera with the
   detector in the loop, against the targets, for a rotating lidar (no
   target), and for persons on legs with the realistic lidar, whose target
   is 0.75 of the first row's speed in the same run (also measured as the
   median ratio of runs taken in turns), after untimed steps of every
   setup; each step broken down into
   physics, lidar, camera, detector, observation and the rest;
3. the throughput of 2 processes through ``AsyncVectorEnv``, with the full
   and the compact ``info``.

Run: ``python benchmarks/bench_env.py [--steps 1000] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections import defaultdict
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import pymunk

import mof_env  # noqa: F401  (registers the ids)
from detector.compile import COMPILED
from mof_env.config import INFO_LEVELS
from mof_env.env import MovingObstaclesEnv
from mof_env.raycasting import cast_arrays, cast_loop

ENV_ID = "mof_env/Navigation-v0"
BASE = {
    "scenario_params": {"n_obstacles": 10, "walkers": "discs"}, "lidar": {"model": "clean"},
    "terminate_on_collision": False, "time_limit": 3600.0,
}
PERSONS = {"scenario_params": {"n_obstacles": 10, "walkers": "persons"}, "lidar": {"model": "realistic"}}
PERSONS_RATIO = 0.75
"""Target: persons with the realistic lidar at this share of the speed of discs with the clean lidar."""
SETUPS: dict[str, tuple[dict[str, Any], float | None]] = {
    "lidar + detector": ({}, 5000.0),
    "lidar + camera + detector": ({"camera": {"enabled": True}}, 1500.0),
    "rotating lidar + detector": ({"lidar": {"model": "clean", "rotating": True}}, None),
    "persons, realistic lidar": (PERSONS, None),
}
PARTS = ("physics", "lidar", "camera", "detector", "observation")
WARM_UP_STEPS = 200
"""Untimed steps of every setup before the first timed one."""


def _env(extra: dict[str, Any]) -> MovingObstaclesEnv:
    env = gym.make(ENV_ID, **(BASE | extra)).unwrapped
    env.reset(seed=0)
    return env


def _run_steps(env: MovingObstaclesEnv, steps: int) -> float:
    """Seconds for ``steps`` env steps with a fixed gentle action."""
    action = np.array([0.6, 0.3], dtype=np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return time.perf_counter() - start


def _timed(store: dict[str, float], part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        store[part] += time.perf_counter() - t
        return out

    return wrapper


def _breakdown(extra: dict[str, Any], steps: int) -> dict[str, float]:
    """Microseconds per env step spent in each part (instrumented run)."""
    env = _env(extra)
    store: dict[str, float] = defaultdict(float)
    ep = env._episode
    ep.world.step = _timed(store, "physics", ep.world.step)
    if ep.lidar:
        for method in ("scan", "cast_slice", "finish"):
            setattr(ep.lidar, method, _timed(store, "lidar", getattr(ep.lidar, method)))
    if ep.camera:
        ep.camera.capture = _timed(store, "camera", ep.camera.capture)
    if ep.perception:
        ep.perception.add_scan = _timed(store, "detector", ep.perception.add_scan)
        ep.perception.add_cloud = _timed(store, "detector", ep.perception.add_cloud)
    env._observe = _timed(store, "observation", env._observe)
    total = _run_steps(env, steps)
    out = {part: 1e6 * store[part] / steps for part in PARTS}
    out["other"] = 1e6 * total / steps - sum(out.values())
    return out


def _persons_ratios(steps: int, repeats: int) -> list[float]:
    """Speed of persons with the realistic lidar over discs with the clean one, each repeat running both in turn
    (so that a change in the machine's load falls on both)."""
    ratios = []
    for _ in range(repeats):
        discs = steps / _run_steps(_env({}), steps)
        persons = steps / _run_steps(_env(PERSONS), steps)
        ratios.append(persons / discs)
    return ratios


def _pymunk_scan(space: pymunk.Space, origin: tuple[float, float], angles: np.ndarray, reach: float) -> np.ndarray:
    """The baseline: one pymunk ray query per beam."""
    ranges = np.full(len(angles), np.inf)
    everything = pymunk.ShapeFilter()
    for i, a in enumerate(angles):
        end = (origin[0] + reach * math.cos(a), origin[1] + reach * math.sin(a))
        hit = space.segment_query_first(origin, end, 0.0, everything)
        if hit is not None:
            ranges[i] = hit.alpha * reach
    return ranges


def _scan_table(repeats: int) -> list[tuple[str, float, float]]:
    env = _env({})
    ep = env._episode
    world = ep.world
    # Take the robot's shape out of the baseline's space: the lidar does not see its own robot.
    robot_shapes = list(world.robot_body.shapes)
    world.space.remove(*robot_shapes)
    for body in world.space.bodies:  # queries read the spatial index, which only steps refresh
        world.space.reindex_shapes_for_body(body)
    pose = world.pose
    positions, _, headings = world.obstacle_state()
    shapes = world.obstacles.shapes(positions, headings)
    rng = np.random.default_rng(0)
    config = ep.lidar.config
    angles = config.angles + pose[2]
    ours = ep.lidar.caster.cast(pose, shapes)
    theirs = _pymunk_scan(world.space, pose[:2], angles, config.range_max)
    mine = np.minimum(ours[0], ours[1])
    mine[mine > config.range_max] = np.inf
    agree = np.isfinite(mine) == np.isfinite(theirs)
    assert agree.mean() > 0.99 and np.allclose(mine[agree & np.isfinite(mine)], theirs[agree & np.isfinite(theirs)], atol=1e-6)

    def per_scan(fn: Callable[[], Any], n: int) -> float:
        samples = []
        for _ in range(repeats):
            t = time.perf_counter()
            for _ in range(n):
                fn()
            samples.append((time.perf_counter() - t) / n)
        return statistics.median(samples)

    seg = ep.lidar.caster.segments
    cast_args = (
        pose[0], pose[1], math.cos(pose[2]), math.sin(pose[2]), ep.lidar.caster.unit, seg.ax, seg.ay, seg.dx, seg.dy,
        shapes.box_centres, np.cos(shapes.box_headings), np.sin(shapes.box_headings), shapes.box_half_sizes,
        shapes.box_ids, shapes.circle_centres, shapes.circle_radii, shapes.circle_ids,
    )
    baseline = per_scan(lambda: _pymunk_scan(world.space, pose[:2], angles, config.range_max), 30)
    rows = [("pymunk segment_query_first per beam (baseline)", baseline)]
    rows.append(("ray casting, whole-array numpy (cast_arrays)", per_scan(lambda: cast_arrays(*cast_args), 300)))
    if COMPILED:
        rows.append(("ray casting, numba loop (cast_loop)", per_scan(lambda: cast_loop(*cast_args), 300)))
    path = "numba" if COMPILED else "numpy"
    whole_scan = per_scan(lambda: ep.lidar.scan(0.0, pose, shapes, rng), 300)
    rows.append((f"whole scan with noise, {path} (Lidar.scan)", whole_scan))
    return [(name, seconds, baseline / seconds) for name, seconds in rows]


def _async_throughput(steps: int, repeats: int, info: str) -> float:
    envs = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="async", vector_kwargs={"context": "spawn"}, info=info, **BASE
    )
    try:
        envs.reset(seed=0)
        actions = np.tile(np.array([0.6, 0.3], dtype=np.float32), (2, 1))
        samples = []
        for _ in range(repeats):
            t = time.perf_counter()
            for _ in range(steps):
                envs.step(actions)
            samples.append(2 * steps / (time.perf_counter() - t))
        return statistics.median(samples)
    finally:
        envs.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000, help="env steps per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"mof_env speed ({ENV_ID}, 10 moving obstacles, control step 0.1 s, physics step 0.05 s); "
          f"medians of {args.repeats} repeats; numba loops {'on' if COMPILED else 'off'}\n")

    print("1. one 360-beam lidar scan")
    print(f"   {'method':<50} {'time/scan':>10} {'speed-up':>9}")
    for name, seconds, ratio in _scan_table(args.repeats):
        print(f"   {name:<50} {1e6 * seconds:>8.1f} us {ratio:>8.1f}x")

    print("\n2. env steps per second, one process")
    header = "   " + f"{'setup':<26} {'steps/s':>8} {'target':>7} {'ratio':>6}" + "".join(f" {p:>11}" for p in PARTS + ("other",))
    print(header)
    print("   " + " " * 50 + "  (us per step)")
    for extra, _ in SETUPS.values():  # compiled loops load on first use: no row's timing pays for it
        _run_steps(_env(extra), WARM_UP_STEPS)
    first_rate = None
    for name, (extra, target) in SETUPS.items():
        rates = []
        for _ in range(args.repeats):
            env = _env(extra)
            rates.append(args.steps / _run_steps(env, args.steps))
        rate = statistics.median(rates)
        first_rate = first_rate or rate
        if extra is PERSONS:
            target = PERSONS_RATIO * first_rate
        parts = [_breakdown(extra, args.steps) for _ in range(max(1, args.repeats // 2))]
        cells = "".join(f" {statistics.median(p[k] for p in parts):>11.1f}" for k in PARTS + ("other",))
        goal = f"{target:>7.0f} {rate / target:>6.2f}" if target else f"{'-':>7} {'-':>6}"
        print(f"   {name:<26} {rate:>8.0f} {goal}{cells}")
    ratios = _persons_ratios(args.steps, args.repeats)
    print(f"   persons, realistic lidar / lidar + detector, runs taken in turns: {statistics.median(ratios):.2f} x "
          f"(target {PERSONS_RATIO}; repeats {' '.join(f'{r:.2f}' for r in ratios)})")

    print("\n3. AsyncVectorEnv, 2 spawned processes, lidar + detector")
    single = statistics.median(args.steps / _run_steps(_env({}), args.steps) for _ in range(args.repeats))
    print(f"   {'one process (baseline)':<36} {single:>8.0f} steps/s")
    for info in INFO_LEVELS:
        pair = _async_throughput(args.steps, args.repeats, info)
        print(f"   {f'2 processes, async, info {info}':<36} {pair:>8.0f} steps/s  ({pair / single:.2f}x)")


if __name__ == "__main__":
    main()
