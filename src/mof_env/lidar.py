"""A 2D lidar (RPLIDAR-like by default): LaserScan-like scans with noise, dropouts and a mounting pose."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detector.compile import COMPILED, njit
from mof_env.geometry import Pose
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes
from mof_env.raycasting import RayCaster
from mof_env.records import ArrayRecord
from mof_env.validation import check_bool, check_int, check_mount, check_number


@dataclass(frozen=True)
class LidarConfig:
    """Beams at ``angle_min + i * 2 pi / n_beams`` (360 deg) or spread over ``fov`` (rad) when smaller."""

    enabled: bool = True
    n_beams: int = 360
    fov: float = 2 * math.pi
    angle_min: float = -math.pi
    range_min: float = 0.15
    range_max: float = 8.0
    rate: float = 11.0
    """Scans per second (Hz)."""
    noise_std: float = 0.01
    """Gaussian range noise (m)."""
    dropout: float = 0.0
    """Probability that a beam returns nothing."""
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Sensor pose (x, y, yaw) in ``base_link``."""

    def __post_init__(self) -> None:
        check_bool("lidar.enabled", self.enabled)
        check_int("lidar.n_beams", self.n_beams, 3, 100_000)
        check_number("lidar.fov", self.fov, 0.0, 2 * math.pi, low_open=True)
        check_number("lidar.angle_min", self.angle_min, -2 * math.pi, 2 * math.pi)
        check_number("lidar.range_min", self.range_min, 0.0, 1000.0)
        check_number("lidar.range_max", self.range_max, 0.0, 1000.0, low_open=True)
        if self.range_max <= self.range_min:
            raise ValueError(f"lidar.range_max ({self.range_max}) must exceed lidar.range_min ({self.range_min})")
        check_number("lidar.rate", self.rate, 0.0, 1000.0, low_open=True)
        check_number("lidar.noise_std", self.noise_std, 0.0, 10.0)
        check_number("lidar.dropout", self.dropout, 0.0, 1.0)
        check_mount("lidar.mount", self.mount, 3)

    @property
    def full_circle(self) -> bool:
        return math.isclose(self.fov, 2 * math.pi)

    @property
    def angle_increment(self) -> float:
        return self.fov / self.n_beams if self.full_circle else self.fov / (self.n_beams - 1)

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the sensor frame (rad)."""
        return self.angle_min + self.angle_increment * np.arange(self.n_beams)


@dataclass(frozen=True, eq=False)
class Scan(ArrayRecord):
    """One scan: ``ranges`` (m, +inf for no return) at ``angle_min + i * angle_increment`` in the sensor frame."""

    stamp: float
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    pose: Pose
    """Sensor pose in the map at ``stamp`` (truth)."""


class Lidar:
    """Produces :class:`Scan` s of the world by vectorised ray casting."""

    def __init__(self, config: LidarConfig, static_map: StaticMap) -> None:
        self.config = config
        self.caster = RayCaster(static_map, config.angles, config.range_max)
        self._angle_increment = config.angle_increment
        self._no_noise, self._no_dropouts = np.zeros(0), np.zeros(0, dtype=bool)

    def scan(self, stamp: float, pose: Pose, shapes: DynamicShapes, rng: np.random.Generator) -> Scan:
        """A scan taken at ``stamp`` from the sensor pose ``pose`` (map frame)."""
        c = self.config
        static, dynamic, _ = self.caster.cast(pose, shapes)
        # The draws of rng.normal(0, noise_std, n), then of the dropouts, in this order.
        noise = rng.standard_normal(c.n_beams) if c.noise_std > 0 else self._no_noise
        dropped = rng.random(c.n_beams) < c.dropout if c.dropout > 0 else self._no_dropouts
        finish = finish_ranges_loop if COMPILED else finish_ranges_arrays
        ranges = finish(static, dynamic, noise, c.noise_std, dropped, c.range_min, c.range_max)
        return Scan(stamp, ranges, c.angle_min, self._angle_increment, c.range_min, c.range_max, pose)


def finish_ranges_arrays(
    static: np.ndarray, dynamic: np.ndarray, noise: np.ndarray, noise_std: float, dropped: np.ndarray,
    range_min: float, range_max: float,
) -> np.ndarray:
    """The nearer of the ``static`` and ``dynamic`` ranges (overwriting ``static``), noisy, dropped, limited.

    ``noise``: standard normal draws (empty: none), scaled by ``noise_std``;
    ``dropped``: booleans, beams returning nothing (empty: none); ranges outside
    [``range_min``, ``range_max``] become +inf.
    """
    ranges = np.minimum(static, dynamic, out=static)
    if noise.shape[0]:
        ranges += noise_std * noise
    if dropped.shape[0]:
        ranges[dropped] = np.inf
    ranges[(ranges < range_min) | (ranges > range_max)] = np.inf
    return ranges


@njit
def finish_ranges_loop(
    static: np.ndarray, dynamic: np.ndarray, noise: np.ndarray, noise_std: float, dropped: np.ndarray,
    range_min: float, range_max: float,
) -> np.ndarray:
    """:func:`finish_ranges_arrays` as one loop over the beams (what numba compiles)."""
    for i in range(static.shape[0]):
        r = static[i] if static[i] <= dynamic[i] or np.isnan(static[i]) else dynamic[i]  # np.minimum's choice
        if noise.shape[0] > 0:
            r = r + noise_std * noise[i]
        if (dropped.shape[0] > 0 and dropped[i]) or r < range_min or r > range_max:
            r = np.inf
        static[i] = r
    return static


__all__ = ["Lidar", "LidarConfig", "Scan", "finish_ranges_arrays", "finish_ranges_loop"]
