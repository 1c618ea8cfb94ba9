"""Accuracy of the paper-faithful preset and of each option beyond the paper, on the same scans.

Three hand-built scenes (exact ray casting of circles and walls, 1 cm range
noise, a 360-beam lidar at 11 Hz, bank of 6):

- crossing: a 0.6 m walker crossing 1.2 m in front of a static sensor at 2 m/s;
- shadow: a walker 0.7 m in front of a wall, static sensor, the room open
  behind the sensor (a closed room around the sensor is one run of more
  than half a turn, which the centre estimate leaves out, shadow or not);
- driving: the sensor drives at 1 m/s (turning at 0 or 1 rad/s) through a
  room with pillars while three people walk.

Per scene and configuration: detection rate (share of scans after the bank
filled in which each trackable walker is reported within 0.5 m), false
reports per scan, and the median errors of position (to the walker's centre)
and velocity, both in the map frame.

    python benchmarks/bench_detector_options.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from detector import Bank, BankConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.scenes import driving_scene, room_walls, scan, score_scene, visible  # noqa: E402

N = 360
STEP = 2 * math.pi / N
ANGLES = -math.pi + STEP * np.arange(N)
RATE = 11.0
STILL = (0.0, 0.0, 0.0)


def walker_scene(x: float, y0: float, speed: float, room: tuple[float, float], scans: int, seed: int,
                 open_behind: bool = False):
    """One 0.3 m walker at ``x`` going +y from ``y0`` at ``speed`` in a walled room, seen by a still sensor.

    ``open_behind``: the room has no wall behind the sensor (at -x).
    """
    rng = np.random.default_rng(seed)
    walls = room_walls(*room)[:3] if open_behind else room_walls(*room)
    velocity = np.array([[0.0, speed]])
    for k in range(scans):
        t = k / RATE
        people = np.array([[x, y0 + speed * t]])
        ranges = scan(ANGLES, circles=[(*people[0], 0.3)], walls=walls)
        seen = [visible(STILL, people[0], 0.3, ranges, ANGLES)]
        yield t, ranges + rng.normal(0.0, 0.01, N), STILL, people, velocity, seen


def score(config: BankConfig, scene) -> tuple[float, float, float, float]:
    bank = Bank(config, angle_min=-math.pi, angle_increment=STEP, n_points=N, range_max=8.0)
    return score_scene(bank, scene)


def configurations() -> dict[str, BankConfig]:
    default = BankConfig.lidar(bank_size=6)
    bank = default.replace(track_layer=None)
    return {
        "paper_laserscan": BankConfig.paper_laserscan(bank_size=6),
        "lidar (project default)": default,
        "lidar, track_layer=None": bank,
        "  without centre estimate": bank.replace(position_estimate="surface"),
        "  without shadow suppression": bank.replace(shadow_suppression=False),
        "  without ego compensation": bank.replace(ego_compensation=False),
        "  without width slack": bank.replace(width_slack=0.0),
    }


def main() -> None:
    scenes = {
        "crossing 1.2 m at 2 m/s": lambda: walker_scene(1.2, -1.6, 2.0, (5.0, 4.0), 30, seed=0),
        "walker before a wall (shadow)": lambda: walker_scene(2.0, -2.0, 1.0, (3.0, 3.0), 40, seed=3,
                                                             open_behind=True),
        "driving 1 m/s, straight": lambda: driving_scene(ANGLES, speed=1.0, yaw_rate=0.0),
        "driving 1 m/s, turning 1 rad/s": lambda: driving_scene(ANGLES, speed=1.0, yaw_rate=1.0),
    }
    for title, make in scenes.items():
        print(title)
        print(f"  {'configuration':32} {'detected':>9} {'false/scan':>11} {'pos err m':>10} {'vel err m/s':>12}")
        for name, config in configurations().items():
            rate, false, pos, vel = score(config, make())
            print(f"  {name:32} {rate:9.2f} {false:11.2f} {pos:10.3f} {vel:12.3f}")
        print()


if __name__ == "__main__":
    main()
