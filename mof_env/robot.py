"""The robot: its configuration and the speed/acceleration limits of its two drive models."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from detector.validation import check_choice, check_number

Kinematics = Literal["unicycle", "holonomic"]


@dataclass(frozen=True)
class RobotConfig:
    """A circular robot. ``unicycle`` takes (v, w); ``holonomic`` takes (vx, vy) in its own frame and keeps its yaw."""

    radius: float = 0.25
    kinematics: Kinematics = "unicycle"
    max_speed: float = 1.0
    """Largest forward speed (unicycle) or speed norm (holonomic), m/s."""
    max_reverse_speed: float = 0.5
    """Largest backward speed of a unicycle, m/s (0: it cannot reverse), so it can back out of a person's way."""
    max_angular_speed: float = 2.0
    """rad/s (unicycle)."""
    max_acceleration: float = 2.0
    """m/s^2, on v (unicycle) or on the velocity vector (holonomic)."""
    max_angular_acceleration: float = 6.0
    """rad/s^2 (unicycle)."""

    def __post_init__(self) -> None:
        check_number("robot.radius", self.radius, 0.0, 5.0, low_open=True)
        check_choice("robot.kinematics", self.kinematics, ("unicycle", "holonomic"))
        check_number("robot.max_speed", self.max_speed, 0.0, 20.0, low_open=True)
        check_number("robot.max_reverse_speed", self.max_reverse_speed, 0.0, 20.0)
        check_number("robot.max_angular_speed", self.max_angular_speed, 0.0, 20.0, low_open=True)
        check_number("robot.max_acceleration", self.max_acceleration, 0.0, math.inf, low_open=True)
        check_number("robot.max_angular_acceleration", self.max_angular_acceleration, 0.0, math.inf, low_open=True)


def limit_command(config: RobotConfig, command: np.ndarray) -> np.ndarray:
    """The command clipped to the robot's speed limits: (v, w) or (vx, vy)."""
    if config.kinematics == "unicycle":
        v, w = command.tolist()
        return np.array([
            min(max(v, -config.max_reverse_speed), config.max_speed),
            min(max(w, -config.max_angular_speed), config.max_angular_speed),
        ])
    speed = math.hypot(command[0], command[1])
    return command * (config.max_speed / speed) if speed > config.max_speed else command.astype(float)


def accelerate(config: RobotConfig, current: np.ndarray, target: np.ndarray, dt: float) -> np.ndarray:
    """The velocity reached from ``current`` toward ``target`` within one step of ``dt`` under the acceleration limits."""
    if config.kinematics == "unicycle":
        dv = config.max_acceleration * dt
        dw = config.max_angular_acceleration * dt
        (v, w), (tv, tw) = current.tolist(), target.tolist()  # Python floats: the same arithmetic, faster
        return np.array([v + min(max(tv - v, -dv), dv), w + min(max(tw - w, -dw), dw)])
    delta = target - current
    norm = math.hypot(delta[0], delta[1])
    limit = config.max_acceleration * dt
    return target.astype(float) if norm <= limit else current + delta * (limit / norm)


def world_velocity(config: RobotConfig, velocity: np.ndarray, yaw: float) -> tuple[float, float, float]:
    """(vx, vy, w) in the map frame of a robot at ``yaw`` moving with its own-frame ``velocity``."""
    c, s = math.cos(yaw), math.sin(yaw)
    a, b = velocity.tolist()
    if config.kinematics == "unicycle":
        return (a * c, a * s, b)
    return (c * a - s * b, s * a + c * b, 0.0)


__all__ = ["Kinematics", "RobotConfig", "accelerate", "limit_command", "world_velocity"]
