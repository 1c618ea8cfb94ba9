"""Observation types and their documented, bounded layouts.

``detected`` / ``oracle`` (flat Box, float32): ``max_objects`` rows of
``(x, y, vx, vy, confidence, present)`` for the nearest objects, nearest
first, then ``goal_x, goal_y``, then the robot's own velocity (``v, w`` for a
unicycle, ``vx, vy`` for a holonomic robot). Object positions are relative to
the robot in its frame (x forward, y left); velocities are the object's
velocity minus the robot's, in the robot frame; empty rows are all zero with
``present = 0``. ``detected`` reads the detector's objects, ``oracle`` the
true obstacle centres within the sensor range (confidence 1).

``lidar`` (flat Box): the scan's ranges, each the minimum over
``lidar_downsample`` neighbouring beams, no return = ``range_max``; then
goal and robot velocity as above.

``dict``: a Dict of the parts named in ``dict_keys`` (``detected`` and
``oracle`` as (max_objects, 6) arrays, ``lidar`` as ranges) plus ``goal``
and ``velocity``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from gymnasium import spaces

from detector.compile import COMPILED, njit
from mof_env.geometry import Pose
from detector.validation import check_choice, check_int, check_number

ObservationType = Literal["detected", "oracle", "lidar", "dict"]
OBJECT_FEATURES = ("x", "y", "vx", "vy", "confidence", "present")
_PARTS = ("detected", "oracle", "lidar")


@dataclass(frozen=True)
class ObservationConfig:
    """Which observation the agent gets, and its size and bounds (m, m/s)."""

    type: ObservationType = "detected"
    max_objects: int = 8
    lidar_downsample: int = 1
    dict_keys: tuple[str, ...] = ("detected", "lidar")
    position_limit: float = 20.0
    """Bound of relative positions and of the goal (m); values beyond are clipped."""
    velocity_limit: float = 6.0
    """Bound of relative velocities (m/s)."""

    def __post_init__(self) -> None:
        check_choice("observation.type", self.type, ("detected", "oracle", "lidar", "dict"))
        check_int("observation.max_objects", self.max_objects, 1, 256)
        check_int("observation.lidar_downsample", self.lidar_downsample, 1, 10_000)
        if not self.dict_keys or any(k not in _PARTS for k in self.dict_keys):
            raise ValueError(f"observation.dict_keys must be a non-empty tuple of {list(_PARTS)}, got {self.dict_keys!r}")
        check_number("observation.position_limit", self.position_limit, 0.0, 1e4, low_open=True)
        check_number("observation.velocity_limit", self.velocity_limit, 0.0, 1e3, low_open=True)

    @property
    def parts(self) -> tuple[str, ...]:
        return self.dict_keys if self.type == "dict" else (self.type,)


class ObservationBuilder:
    """Builds observations of the configured type; :attr:`space` is its Gymnasium space."""

    def __init__(self, config: ObservationConfig, velocity_bound: float, n_beams: int | None, range_max: float) -> None:
        self.config = config
        if "lidar" in config.parts:
            if n_beams is None:
                raise ValueError("observation 'lidar' needs the lidar: set lidar.enabled=True")
            if n_beams % config.lidar_downsample:
                raise ValueError(
                    f"observation.lidar_downsample ({config.lidar_downsample}) must divide lidar.n_beams ({n_beams})"
                )
        self.n_ranges = (n_beams or 0) // config.lidar_downsample
        self.range_max = range_max
        k, p, v = config.max_objects, config.position_limit, config.velocity_limit
        row_high = np.array([p, p, v, v, 1.0, 1.0], dtype=np.float32)
        self.objects_low = np.tile(np.array([-p, -p, -v, -v, 0.0, 0.0], dtype=np.float32), (k, 1))
        self.objects_high = np.tile(row_high, (k, 1))
        self.tail_high = np.array([p, p, velocity_bound, velocity_bound], dtype=np.float32)
        self.tail_low = -self.tail_high
        self.space = self._space()

    def _space(self) -> spaces.Space:
        c = self.config
        tail = spaces.Box(-self.tail_high, self.tail_high, dtype=np.float32)
        objects = spaces.Box(self.objects_low, self.objects_high, dtype=np.float32)
        ranges = spaces.Box(0.0, self.range_max, shape=(self.n_ranges,), dtype=np.float32)
        if c.type == "dict":
            parts: dict[str, spaces.Space] = {k: ranges if k == "lidar" else objects for k in c.dict_keys}
            parts["goal"] = spaces.Box(-self.tail_high[:2], self.tail_high[:2], dtype=np.float32)
            parts["velocity"] = spaces.Box(-self.tail_high[2:], self.tail_high[2:], dtype=np.float32)
            return spaces.Dict(parts)
        head = ranges if c.type == "lidar" else objects
        low = np.concatenate((head.low.reshape(-1), tail.low))
        high = np.concatenate((head.high.reshape(-1), tail.high))
        return spaces.Box(low, high, dtype=np.float32)

    def objects(
        self, positions: np.ndarray, velocities: np.ndarray, confidence: np.ndarray,
        robot_pose: Pose, robot_velocity_map: np.ndarray,
    ) -> np.ndarray:
        """(max_objects, 6) rows for the nearest objects given in ``map``."""
        out = np.zeros((self.config.max_objects, 6), dtype=np.float32)
        if len(positions) == 0:
            return out
        rows = object_rows_loop if COMPILED else object_rows_arrays
        rows(
            positions, velocities, confidence, float(robot_pose[0]), float(robot_pose[1]), math.cos(robot_pose[2]),
            math.sin(robot_pose[2]), float(robot_velocity_map[0]), float(robot_velocity_map[1]),
            self.objects_low, self.objects_high, out,
        )
        return out

    def ranges(self, scan_ranges: np.ndarray) -> np.ndarray:
        """Downsampled ranges, no return as ``range_max``, whichever way the lidar encodes it (inf, NaN, 0 or past
        ``range_max``)."""
        r = np.minimum(scan_ranges, self.range_max)
        r[~(r > 0.0)] = self.range_max  # NaN and 0: no return
        return r.reshape(self.n_ranges, self.config.lidar_downsample).min(axis=1).astype(np.float32)

    def build(self, parts: dict[str, np.ndarray], goal: np.ndarray, velocity: np.ndarray) -> Any:
        """The observation from its computed ``parts`` (keys of :attr:`ObservationConfig.parts`)."""
        if self.config.type == "dict":
            tail = np.clip(np.concatenate((goal, velocity)).astype(np.float32), self.tail_low, self.tail_high)
            out = {k: parts[k] for k in self.config.dict_keys}
            out["goal"], out["velocity"] = tail[:2], tail[2:]
            return out
        head = parts[self.config.type].reshape(-1)
        flat = np.empty(len(head) + 4, dtype=np.float32)
        flat[: len(head)] = head
        tail = flat[len(head):]
        tail[:2] = goal
        tail[2:] = velocity
        np.minimum(np.maximum(tail, self.tail_low, out=tail), self.tail_high, out=tail)
        return flat


def object_rows_arrays(
    positions: np.ndarray, velocities: np.ndarray, confidence: np.ndarray, px: float, py: float, c: float, s: float,
    vx: float, vy: float, low: np.ndarray, high: np.ndarray, out: np.ndarray,
) -> None:
    """Fill ``out`` (K, 6) with the rows of the K nearest of N >= 1 objects, clipped to [``low``, ``high``].

    The robot is at (``px``, ``py``) with heading cosine ``c`` and sine ``s``
    and map velocity (``vx``, ``vy``).
    """
    dx, dy = positions[:, 0] - px, positions[:, 1] - py
    x, y = c * dx + s * dy, -s * dx + c * dy
    order = np.argsort(np.hypot(x, y), kind="stable")[: out.shape[0]]
    n = len(order)
    nearest = velocities[order]
    dvx, dvy = nearest[:, 0] - vx, nearest[:, 1] - vy
    rows = out[:n]
    rows[:, 0] = x[order]
    rows[:, 1] = y[order]
    rows[:, 2] = c * dvx + s * dvy
    rows[:, 3] = -s * dvx + c * dvy
    rows[:, 4] = confidence[order]
    rows[:, 5] = 1.0
    # np.clip's own checks cost more than the clipping of a few rows: the same bounds, applied directly.
    np.minimum(np.maximum(out, low, out=out), high, out=out)


@njit
def object_rows_loop(
    positions: np.ndarray, velocities: np.ndarray, confidence: np.ndarray, px: float, py: float, c: float, s: float,
    vx: float, vy: float, low: np.ndarray, high: np.ndarray, out: np.ndarray,
) -> None:
    """:func:`object_rows_arrays` as loops over the objects (what numba compiles); ``out`` starts all zero."""
    n = positions.shape[0]
    x, y, distance = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        dx, dy = positions[i, 0] - px, positions[i, 1] - py
        x[i], y[i] = c * dx + s * dy, -s * dx + c * dy
        distance[i] = np.hypot(x[i], y[i])  # libm's hypot, as numpy's (math.hypot need not round alike)
    order = np.argsort(distance, kind="mergesort")  # stable, as the array version's sort
    for j in range(min(n, out.shape[0])):
        i = order[j]
        dvx, dvy = velocities[i, 0] - vx, velocities[i, 1] - vy
        out[j, 0], out[j, 1] = x[i], y[i]
        out[j, 2], out[j, 3] = c * dvx + s * dvy, -s * dvx + c * dvy
        out[j, 4], out[j, 5] = confidence[i], 1.0
    for j in range(out.shape[0]):
        for f in range(6):
            v = out[j, f]
            v = v if v >= low[j, f] else low[j, f]
            out[j, f] = v if v <= high[j, f] else high[j, f]


__all__ = [
    "OBJECT_FEATURES",
    "ObservationBuilder",
    "ObservationConfig",
    "ObservationType",
    "object_rows_arrays",
    "object_rows_loop",
]
