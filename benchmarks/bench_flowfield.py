"""Speed of the flow-field planner: one control command, and the whole field on a plot grid.

Prints a table of medians over repeats. Baselines measured in the same run:
the published configuration for the command, and one pass over all grid
points at once (no blocking) for the grid.

    python benchmarks/bench_flowfield.py [--repeats 7] [--objects 10]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable

import numpy as np

from flowfield import FlowFieldConfig, FlowFieldPlanner, StaticMap

COMMAND_TARGET_US = 200.0
GRID_TARGET_MS = 50.0


def _office() -> StaticMap:
    """A 20 m x 12 m room with four boxes and a partition, at 5 cm."""
    w, h = 20.0, 12.0
    walls = np.array([[[0, 0], [w, 0]], [[w, 0], [w, h]], [[w, h], [0, h]], [[0, h], [0, 0]],
                      [[10, 0], [10, 7]]], float)
    boxes = [np.array([[x, y], [x + 1.5, y], [x + 1.5, y + 1.0], [x, y + 1.0]])
             for x, y in [(3, 2), (5, 8), (14, 3), (16, 8)]]
    return StaticMap.from_geometry(walls, boxes, bounds=(-0.2, -0.2, w + 0.2, h + 0.2), resolution=0.05)


def _planner(config: FlowFieldConfig) -> FlowFieldPlanner:
    planner = FlowFieldPlanner(_office(), robot_radius=0.25, config=config)
    planner.set_goal((1.5, 1.5), (18.5, 1.5))
    return planner


def _time_per_call(fn: Callable[[], object], calls: int, repeats: int) -> list[float]:
    """Seconds per call, one figure per repeat."""
    fn()
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        out.append((time.perf_counter() - start) / calls)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per case (median reported)")
    parser.add_argument("--objects", type=int, default=10, help="moving objects around the robot")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    positions = rng.uniform([1.0, 1.0], [19.0, 11.0], size=(args.objects, 2))
    velocities = rng.normal(0.0, 0.8, size=(args.objects, 2))
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    lidar = np.column_stack([6.0 + 3.0 * np.cos(angles), 4.0 + 3.0 * np.sin(angles)])
    pose, velocity = (6.0, 4.0, 0.3), (0.6, 0.2)
    default, published = _planner(FlowFieldConfig()), _planner(FlowFieldConfig.published())
    xs, ys = np.linspace(0.0, 20.0, 200), np.linspace(0.0, 12.0, 200)
    gx, gy = np.meshgrid(xs, ys)
    grid_points = np.column_stack([gx.ravel(), gy.ravel()])

    rows: list[tuple[str, float, float, str, str]] = []

    def add(name: str, seconds: list[float], unit: float, target: str, baseline: float | None) -> float:
        median = statistics.median(seconds)
        ratio = f"{median / baseline:.2f}" if baseline else "(baseline)"
        rows.append((name, median * unit, min(seconds) * unit, target, ratio))
        return median

    n = args.objects
    base = add(f"command, published config, {n} objects [us]",
               _time_per_call(lambda: published.command(pose, velocity, positions, velocities), 500, args.repeats),
               1e6, "", None)
    add(f"command, default config, {n} objects [us]",
        _time_per_call(lambda: default.command(pose, velocity, positions, velocities), 500, args.repeats),
        1e6, f"<= {COMMAND_TARGET_US:.0f}", base)
    add(f"command, default config, {n} objects + 360 lidar returns [us]",
        _time_per_call(lambda: default.command(pose, velocity, positions, velocities, lidar), 500, args.repeats),
        1e6, "", base)
    moments = np.broadcast_to(np.array(velocity), grid_points.shape)
    one_pass = _time_per_call(lambda: default.field_at(grid_points, moments, positions, velocities),
                              3, args.repeats)
    base = add(f"field 200x200, one pass over all points, {n} objects [ms]", one_pass, 1e3, "", None)
    add(f"field_on_grid 200x200, {n} objects [ms]",
        _time_per_call(lambda: default.field_on_grid(xs, ys, positions, velocities), 3, args.repeats),
        1e3, f"<= {GRID_TARGET_MS:.0f}", base)
    add(f"field_on_grid 200x200, {n} objects + 360 lidar returns [ms]",
        _time_per_call(lambda: default.field_on_grid(xs, ys, positions, velocities, lidar), 3, args.repeats),
        1e3, "", base)
    add("set_goal (plan on a 404x244 grid) [ms]",
        _time_per_call(lambda: default.set_goal((1.5, 1.5), (18.5, 1.5)), 2, args.repeats), 1e3, "", None)

    width = max(len(r[0]) for r in rows)
    print(f"{'case':<{width}} | {'median':>9} | {'min':>9} | {'target':>7} | ratio vs baseline")
    print(f"{'-' * width}-|-{'-' * 9}-|-{'-' * 9}-|-{'-' * 7}-|-{'-' * 17}")
    for name, median, low, target, ratio in rows:
        print(f"{name:<{width}} | {median:9.1f} | {low:9.1f} | {target:>7} | {ratio}")
    print(f"\nmedians over {args.repeats} repeats; {n} objects at random positions and velocities (seed 0)")


if __name__ == "__main__":
    main()
