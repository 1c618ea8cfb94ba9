"""What real lidars return, beside the simulated ones: invalid beams by encoding, quantisation, isolated returns,
mixed pixels, returns per leg.

Reads the shared real recordings (and any other ROS recording given) and
prints one table row per LaserScan topic, then the same statistics of the
simulator's lidar (the URG-04LX preset of those recordings, realistic and
clean) standing still in a room while persons walk past it
(:func:`simulated_scans`). These are the figures a realistic simulated
lidar has to reproduce:

- ``valid``: share of beams with a range in [range_min, range_max];
- ``nan`` / ``inf`` / ``below min``: how the others are encoded (Hokuyo
  drivers report error codes as ranges under range_min);
- ``quantum``: the smallest step between two ranges (mm);
- ``isolated``: share of valid beams whose two neighbours are invalid;
- ``mixed/jump``: of the range jumps over 0.5 m between two beams one apart,
  the share with a middle beam more than 0.1 m from both (a mixed return
  between a near edge and the background);
- ``leg beams``: for a sensor standing still, the median (quartiles) of the
  returns in a leg-sized foreground run (0.05-0.25 m wide, within 4 m,
  at least 0.3 m in front of the beam's median range over the recording).

Usage: ``python benchmarks/lidar_statistics.py [RECORDING ...]`` (default:
the shared recordings).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from detector.bag import read_messages
from mof_env.behaviours import RandomWaypoints
from mof_env.lidar import Lidar, LidarConfig
from mof_env.maps import StaticMap
from mof_env.obstacles import ObstacleSpec, Obstacles
from mof_env.robot import RobotConfig
from mof_env.world import World

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real_scans"
DEFAULT_RECORDINGS = (
    SHARED / "leg_tracker_demo_stationary_simple_environment.bag",
    SHARED / "obstacle_detector_scans_demo.bag",
)
JUMP = 0.5
MIXED_MARGIN = 0.1
LEG_WIDTH = (0.05, 0.25)
LEG_RANGE = 4.0
FOREGROUND = 0.3
RUN_STEP = 0.1


def scan_statistics(ranges: np.ndarray, range_min: float, range_max: float) -> dict[str, float]:
    """Invalid-beam encodings, quantisation, isolated returns and mixed pixels of scans (S, N)."""
    r = np.asarray(ranges, dtype=float)
    valid = np.isfinite(r) & (r >= range_min) & (r <= range_max)
    steps = np.diff(np.unique(r[valid]))
    a, b, c = r[:, :-2], r[:, 1:-1], r[:, 2:]
    three = valid[:, :-2] & valid[:, 1:-1] & valid[:, 2:]
    with np.errstate(invalid="ignore"):
        jump = three & (np.abs(a - c) > JUMP)
        mixed = jump & (b > np.minimum(a, c) + MIXED_MARGIN) & (b < np.maximum(a, c) - MIXED_MARGIN)
    isolated = valid[:, 1:-1] & ~valid[:, :-2] & ~valid[:, 2:]
    return {
        "valid": float(valid.mean()),
        "nan": float(np.isnan(r).mean()),
        "inf": float(np.isinf(r).mean()),
        "below_min": float((np.isfinite(r) & (r < range_min)).mean()),
        "above_max": float((np.isfinite(r) & (r > range_max)).mean()),
        "quantum_mm": float(1000 * steps[steps > 0].min()) if (steps > 0).any() else float("nan"),
        "isolated": float(isolated.sum() / max(valid.sum(), 1)),
        "mixed_per_jump": float(mixed.sum() / max(jump.sum(), 1)),
        "jumps_per_scan": float(jump.sum() / len(r)),
    }


def leg_returns(ranges: np.ndarray, range_min: float, range_max: float, increment: float) -> np.ndarray:
    """Beam counts of leg-sized foreground runs in scans (S, N) of a sensor that stands still."""
    r = np.where((ranges >= range_min) & (ranges <= range_max), ranges, np.nan)
    background = np.nanmedian(np.where(np.isfinite(r), r, range_max), axis=0)
    counts = []
    for scan in r:
        front = np.isfinite(scan) & (scan < background - FOREGROUND) & (scan < LEG_RANGE)
        start = None
        for i in range(len(scan) + 1):
            inside = i < len(scan) and front[i] and (start is None or abs(scan[i] - scan[i - 1]) < RUN_STEP)
            if inside and start is None:
                start = i
            elif not inside and start is not None:
                width = np.nanmean(scan[start:i]) * increment * (i - start)
                if LEG_WIDTH[0] <= width <= LEG_WIDTH[1]:
                    counts.append(i - start)
                start = i if i < len(scan) and front[i] else None
    return np.array(counts, dtype=int)


def topic_rows(path: Path) -> list[dict[str, object]]:
    """One row of statistics per LaserScan topic of a recording."""
    by_topic: dict[str, list] = {}
    for msg in read_messages(path):
        if hasattr(msg, "ranges"):
            by_topic.setdefault(msg.topic, []).append(msg)
    rows = []
    for topic, msgs in by_topic.items():
        first = msgs[0]
        ranges = np.array([m.ranges for m in msgs], dtype=float)
        rows.append(_row(path.name, topic, ranges, first.range_min, first.range_max, first.angle_increment))
    return rows


SIM_ROOM = (-1.0, -3.5, 6.0, 3.5)
"""The simulated room (xmin, ymin, xmax, ymax), m: the lidar at the origin faces +x, 5-6 m from the far wall."""
SIM_WALK_REGION = (1.0, -3.0, 5.0, 3.0)
SIM_PHYSICS_DT = 0.02


def simulated_scans(
    config: LidarConfig, n_persons: int = 4, seconds: float = 30.0, seed: int = 0
) -> np.ndarray:
    """Ranges (S, N) of a lidar standing still at the origin while ``n_persons`` walk between random points ahead."""
    rng = np.random.default_rng(seed)
    room = StaticMap.rectangle(*SIM_ROOM, name="statistics_room")
    starts = np.column_stack((rng.uniform(1.5, 4.5, n_persons), np.linspace(-2.5, 2.5, n_persons)))
    specs = [
        ObstacleSpec(RandomWaypoints(SIM_WALK_REGION, speed=(0.5, 1.5), pause=(0.0, 1.0), start=tuple(p)), shape="person")
        for p in starts.tolist()
    ]
    obstacles = Obstacles(specs, None, rng, seconds + 1.0, room, SIM_PHYSICS_DT, 0.3)
    robot = RobotConfig()
    world = World(room, robot, (-0.5, 0.0, 0.0), obstacles, SIM_PHYSICS_DT)
    lidar = Lidar(config, room)
    scans, count = [], 0
    while world.time < seconds:
        world.step(np.zeros(2))
        while count / config.rate <= world.time + 1e-9:
            stamp = count / config.rate
            count += 1
            scans.append(lidar.scan(stamp, (0.0, 0.0, 0.0), world.shapes_at(stamp), rng).ranges)
    return np.array(scans)


def simulated_rows(n_persons: int = 4, seconds: float = 30.0) -> list[dict[str, object]]:
    """The statistics of the simulator's URG-04LX preset, realistic and clean, in :data:`SIM_ROOM`."""
    realistic = LidarConfig.urg_04lx()
    rows = []
    for name, config in (("realistic", realistic), ("clean", replace(realistic, model="clean"))):
        ranges = simulated_scans(config, n_persons, seconds)
        rows.append(_row(f"simulated, {n_persons} persons", f"urg_04lx {name}", ranges, config.range_min,
                         config.range_max, config.angle_increment))
    return rows


def _row(recording: str, topic: str, ranges: np.ndarray, range_min: float, range_max: float,
         increment: float) -> dict[str, object]:
    row: dict[str, object] = {"recording": recording, "topic": topic, "beams": ranges.shape[1], "scans": len(ranges)}
    row.update(scan_statistics(ranges, range_min, range_max))
    legs = leg_returns(ranges, range_min, range_max, increment)
    row["leg_runs"] = int(legs.size)
    row["leg_beams"] = np.percentile(legs, [25, 50, 75]).tolist() if legs.size else []
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("recordings", nargs="*", type=Path, default=list(DEFAULT_RECORDINGS))
    args = parser.parse_args(argv)
    missing = [p for p in args.recordings if not p.exists()]
    if missing:
        print(f"lidar_statistics: recording(s) not found: {', '.join(map(str, missing))}", file=sys.stderr)
        return 2
    print("| recording | topic | beams | valid | nan | inf | below min | quantum mm | isolated | mixed/jump | "
          "leg runs | leg beams (25/50/75 %) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = [row for path in args.recordings for row in topic_rows(path)] + simulated_rows()
    for row in rows:
        legs = "/".join(f"{v:g}" for v in row["leg_beams"]) or "-"
        print(f"| {row['recording']} | {row['topic']} | {row['beams']} | {row['valid']:.3f} | {row['nan']:.3f} | "
              f"{row['inf']:.3f} | {row['below_min']:.3f} | {row['quantum_mm']:.1f} | {row['isolated']:.3f} | "
              f"{row['mixed_per_jump']:.3f} | {row['leg_runs']} | {legs} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
