"""Odometry: the robot's pose in ``odom`` (dead reckoning from its start, optionally drifting) and in ``map`` (truth)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mof_env.geometry import Pose, compose, relative, wrap_angle
from detector.validation import check_number


@dataclass(frozen=True)
class OdometryConfig:
    """How dead reckoning drifts: a scale error of the distance, and errors that grow as random walks.

    A random walk's error grows with the square root of what it accumulates
    over (metres travelled, radians turned), whatever the physics step.
    """

    scale_error: float = 0.0
    """Std of the episode's relative error of every travelled distance (wheel radii known to, e.g., 1 %)."""
    translation_noise: float = 0.0
    """Std of the distance error after 1 m travelled (m), a random walk along the motion."""
    rotation_noise: float = 0.0
    """Std of the heading error after turning 1 rad (rad), a random walk."""
    yaw_drift: float = 0.0
    """Std of the heading error after 1 m travelled (rad), a random walk (wheel slip, uneven floors)."""

    def __post_init__(self) -> None:
        check_number("odometry.scale_error", self.scale_error, 0.0, 0.5)
        check_number("odometry.translation_noise", self.translation_noise, 0.0, 1.0)
        check_number("odometry.rotation_noise", self.rotation_noise, 0.0, 1.0)
        check_number("odometry.yaw_drift", self.yaw_drift, 0.0, 1.0)

    @classmethod
    def realistic(cls) -> OdometryConfig:
        """Wheel odometry of an indoor differential-drive robot: 1 % scale error, 1 cm and 10 mrad of random
        error per metre, 20 mrad per radian turned (after 10 m about 10 cm and 2 degrees off)."""
        return cls(scale_error=0.01, translation_noise=0.01, rotation_noise=0.02, yaw_drift=0.01)

    @property
    def drifts(self) -> bool:
        return self.scale_error > 0 or self.translation_noise > 0 or self.rotation_noise > 0 or self.yaw_drift > 0


class Odometry:
    """Integrates the robot's true motion, step by step, into a pose in ``odom`` (origin: the start pose).

    ``map`` is the true pose: a robot localized in its map, whose ``odom``
    drifts away from it as the config says.
    """

    def __init__(self, config: OdometryConfig, start: Pose, rng: np.random.Generator | None = None) -> None:
        self.config = config
        self.start = start
        self.pose: Pose = (0.0, 0.0, 0.0)
        self.pose_before: Pose = self.pose
        if config.scale_error > 0 and rng is None:
            raise ValueError("odometry with a scale_error needs a random generator to draw the episode's error")
        self.scale = 1.0 + (config.scale_error * float(rng.normal()) if config.scale_error > 0 else 0.0)
        """The episode's factor on every travelled distance."""

    def update(self, map_before: Pose, map_after: Pose, rng: np.random.Generator) -> None:
        """Account for one physics step of true motion ``map_before`` -> ``map_after``."""
        self.pose_before = self.pose
        if not self.config.drifts:
            self.pose = relative(self.start, map_after)
            return
        dx, dy, dyaw = relative(map_before, map_after)
        c = self.config
        distance = float(np.hypot(dx, dy))
        along, turn, drift = rng.normal(0.0, 1.0, 3)
        factor = self.scale + (c.translation_noise * along / np.sqrt(distance) if distance > 0 else 0.0)
        noisy_yaw = dyaw + c.rotation_noise * np.sqrt(abs(dyaw)) * turn + c.yaw_drift * np.sqrt(distance) * drift
        self.pose = compose(self.pose, (dx * factor, dy * factor, noisy_yaw))

    def pose_at(self, fraction: float) -> Pose:
        """The odom pose a ``fraction`` (0..1) of the way through the last step."""
        x0, y0, a0 = self.pose_before
        x1, y1, a1 = self.pose
        return (
            x0 + fraction * (x1 - x0), y0 + fraction * (y1 - y0),
            float(wrap_angle(a0 + fraction * wrap_angle(a1 - a0))),
        )


__all__ = ["Odometry", "OdometryConfig"]
