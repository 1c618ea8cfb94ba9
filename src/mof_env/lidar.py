"""A 2D lidar (RPLIDAR-like by default): LaserScan-like scans with noise, dropouts and a mounting pose."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mof_env.geometry import Pose
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes
from mof_env.raycasting import RayCaster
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


@dataclass(frozen=True)
class Scan:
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

    def scan(self, stamp: float, pose: Pose, shapes: DynamicShapes, rng: np.random.Generator) -> Scan:
        """A scan taken at ``stamp`` from the sensor pose ``pose`` (map frame)."""
        c = self.config
        static, dynamic, _ = self.caster.cast(pose, shapes)
        ranges = np.minimum(static, dynamic, out=static)
        if c.noise_std > 0:
            ranges += c.noise_std * rng.standard_normal(c.n_beams)  # the draws of rng.normal(0, noise_std)
        if c.dropout > 0:
            ranges[rng.random(c.n_beams) < c.dropout] = np.inf
        ranges[(ranges < c.range_min) | (ranges > c.range_max)] = np.inf
        return Scan(stamp, ranges, c.angle_min, c.angle_increment, c.range_min, c.range_max, pose)


__all__ = ["Lidar", "LidarConfig", "Scan"]
