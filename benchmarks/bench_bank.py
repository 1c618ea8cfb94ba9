"""Speed of ``Bank.add_scan``: a walled room with 5 moving objects, and the worst case.

Table 1: a 360-beam lidar at 11 Hz (bank of 6, 1 cm range noise) in a
10 m x 8 m room with 5 walkers of 0.7 m, for the paper-faithful preset, the
project's default (the track layer) and the bank alone (Algorithm 1's report,
``track_layer=None``), and, as the baseline in the same run, a straightforward
pure-Python Algorithm 1 (``tests/reference_algorithm.py``). Median and 90th percentile of the time
per scan, over all scans of several passes.

Table 3: a 768-beam lidar at leg height, 10 people walking on two legs: the
bank alone and the default with the track layer, and their ratio.

Table 2: the worst case for tracking, every beam part of a reported object
(runs of ``th_pts_min`` beams, all moving), for n = 360, 1440 and 5760 beams:
the time per beam stays flat when the cost is O(m n).

One process, one core:

    python benchmarks/bench_bank.py [--passes 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from detector import Bank, BankConfig, ConstantConfidence

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.reference_algorithm import ReferenceBank  # noqa: E402
from tests.scenes import room_walls, scan  # noqa: E402

TARGET_US = 50.0
TRACKS = "lidar, project default (Bank)"
ALONE = "lidar, track_layer=None (Bank)"
RATE = 11.0
POSES = dict.fromkeys(("base_link", "odom", "map"), (0.0, 0.0, 0.0))


def room_scans(n: int = 360, count: int = 220, seed: int = 7) -> list[tuple[float, np.ndarray]]:
    """Scans of 5 walkers bouncing around a walled room, seen from its middle."""
    rng = np.random.default_rng(seed)
    angles = -math.pi + (2 * math.pi / n) * np.arange(n)
    walls = room_walls(5.0, 4.0)
    position = rng.uniform(-3.5, 3.5, (5, 2))
    position[:, 0] += np.where(position[:, 0] > 0, 1.0, -1.0)
    velocity = rng.uniform(-1.2, 1.2, (5, 2))
    out = []
    for k in range(count):
        position += velocity / RATE
        bounce = np.abs(position) > (4.3, 3.3)
        velocity[bounce] *= -1
        ranges = scan(angles, circles=[(x, y, 0.35) for x, y in position], walls=walls)
        out.append((k / RATE, ranges + rng.normal(0.0, 0.01, n)))
    return out


def worst_case_scans(n: int, count: int = 60, pts: int = 4) -> list[tuple[float, np.ndarray]]:
    """Every ``pts`` beams one object, the whole pattern turning by one beam per scan."""
    pattern = np.where((np.arange(n) // pts) % 2 == 0, 2.0, 3.0)
    return [(k / RATE, np.roll(pattern, k)) for k in range(count)]


def time_stream(add: Callable[[float, np.ndarray], object], scans: list[tuple[float, np.ndarray]], warm: int) -> list[float]:
    """Seconds per call of ``add`` for each scan after the first ``warm`` ones."""
    times = []
    for i, (t, ranges) in enumerate(scans):
        start = time.perf_counter()
        add(t, ranges)
        if i >= warm:
            times.append(time.perf_counter() - start)
    return times


def lidar_bank(config: BankConfig, n: int, **kwargs) -> Bank:
    return Bank(config, angle_min=-math.pi, angle_increment=2 * math.pi / n, n_points=n, range_max=8.0, **kwargs)


def room_table(passes: int) -> None:
    scans = room_scans()
    configs = {"paper_laserscan (Bank)": BankConfig.paper_laserscan(bank_size=6),
               ALONE: BankConfig.lidar(bank_size=6, track_layer=None),
               TRACKS: BankConfig.lidar(bank_size=6)}
    rows: dict[str, list[float]] = {label: [] for label in (*configs, "pure-Python Algorithm 1")}
    found: dict[str, int] = {}
    for _ in range(passes):
        for label, config in configs.items():
            bank = lidar_bank(config, 360)
            reported = []
            rows[label] += time_stream(lambda t, r: reported.append(len(bank.add_scan(t, r, POSES))), scans, warm=6)
            found[label] = sum(reported)
        reference = ReferenceBank(BankConfig.paper_laserscan(bank_size=6), -math.pi, 2 * math.pi / 360, 360, 0.0, 8.0)
        reported = []
        rows["pure-Python Algorithm 1"] += time_stream(lambda t, r: reported.append(len(reference.add_scan(t, r))), scans, warm=6)
        found["pure-Python Algorithm 1"] = sum(reported)
    baseline = statistics.median(rows["pure-Python Algorithm 1"])
    print(f"Bank.add_scan, 360 beams, bank of 6, 5 walkers in a walled room ({len(scans)} scans x {passes} passes)")
    print(f"{'implementation':32} {'median us':>10} {'p90 us':>9} {'scans/s':>9} {'x faster':>9} {'objects/scan':>13}")
    for label, times in rows.items():
        median = statistics.median(times)
        p90 = float(np.percentile(times, 90))
        print(f"{label:32} {median * 1e6:10.1f} {p90 * 1e6:9.1f} {1 / median:9.0f} {baseline / median:9.1f} "
              f"{found[label] / (len(scans) - 6):13.2f}")
    ratio = statistics.median(rows[TRACKS]) / statistics.median(rows[ALONE])
    print(f"target: median <= {TARGET_US:.0f} us; the authors' C++ node: ~1200 us of CPU per scan (ROS included)")
    print(f"the default (the track layer): {ratio:.1f}x the bank alone, Algorithm 1's report (target <= 1.5x)\n")


def legged_scans(n: int = 768, people: int = 10, count: int = 120, seed: int = 3) -> list[tuple[float, np.ndarray]]:
    """Scans at leg height of ``people`` walking on two legs (``mof_env.gait``) in a 16 m x 12 m room."""
    from mof_env.gait import Gait, GaitConfig

    rng = np.random.default_rng(seed)
    angles = -math.pi + (2 * math.pi / n) * np.arange(n)
    walls = room_walls(8.0, 6.0)
    position = rng.uniform((-6.5, -4.5), (6.5, 4.5), (people, 2))
    velocity = rng.uniform(-1.2, 1.2, (people, 2))
    gait = Gait(GaitConfig(), position, np.arctan2(velocity[:, 1], velocity[:, 0]))
    out = []
    for k in range(count):
        position += velocity / RATE
        bounce = np.abs(position) > (7.0, 5.0)
        velocity[bounce] *= -1
        feet = gait.update(1 / RATE, position, velocity, np.arctan2(velocity[:, 1], velocity[:, 0]))
        ranges = scan(angles, circles=[(x, y, 0.06) for x, y in feet.reshape(-1, 2)], walls=walls)
        out.append((k / RATE, ranges + rng.normal(0.0, 0.01, n)))
    return out


def legged_table(passes: int) -> None:
    scans = legged_scans()
    configs = {ALONE: BankConfig.lidar(bank_size=6, track_layer=None), TRACKS: BankConfig.lidar(bank_size=6)}
    rows: dict[str, list[float]] = {label: [] for label in configs}
    for _ in range(passes):
        for label, config in configs.items():
            bank = lidar_bank(config, 768)
            rows[label] += time_stream(lambda t, r: bank.add_scan(t, r, POSES), scans, warm=6)
    print(f"Bank.add_scan, 768 beams, bank of 6, 10 people on two legs ({len(scans)} scans x {passes} passes)")
    print(f"{'implementation':32} {'median us':>10} {'p90 us':>9} {'x bank':>7}")
    alone = statistics.median(rows[ALONE])
    for label, times in rows.items():
        median = statistics.median(times)
        print(f"{label:32} {median * 1e6:10.1f} {float(np.percentile(times, 90)) * 1e6:9.1f} {median / alone:7.1f}")
    print()


def scaling_table(passes: int) -> None:
    print("worst case: every beam in a reported object (runs of 4 beams, all moving), bank of 6")
    print(f"{'beams':>6} {'objects':>8} {'median us':>10} {'us per beam':>12}")
    for n in (360, 1440, 5760):
        scans = worst_case_scans(n)
        times: list[float] = []
        objects = 0
        for _ in range(passes):
            config = BankConfig.paper_laserscan(bank_size=6, th_conf_min=0.0, th_speed_min=0.0)
            bank = lidar_bank(config, n, confidence=ConstantConfidence(1.0))
            counts = []
            times += time_stream(lambda t, r: counts.append(len(bank.add_scan(t, r, POSES))), scans, warm=6)
            objects = counts[-1]
        median = statistics.median(times)
        print(f"{n:6d} {objects:8d} {median * 1e6:10.1f} {median * 1e6 / n:12.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=5)
    args = parser.parse_args()
    room_table(args.passes)
    legged_table(args.passes)
    scaling_table(args.passes)


if __name__ == "__main__":
    main()
