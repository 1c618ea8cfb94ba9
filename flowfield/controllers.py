"""Controllers turning a field vector into a velocity command, for a unicycle and for a holonomic robot."""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

from flowfield.config import ControllerConfig


class UnicycleCommand(NamedTuple):
    """Forward speed ``v`` (m/s, negative when backing away) and turn rate ``w`` (rad/s, CCW positive)."""

    v: float
    w: float


class HolonomicCommand(NamedTuple):
    """Planar velocity in ``map`` (m/s)."""

    vx: float
    vy: float


def speed_limit(config: ControllerConfig, field_norm: float, clearance: float, goal_distance: float) -> float:
    """Allowed speed: ``v_max`` scaled by tanh laws of the clearance, the goal distance and the field's size."""
    near_obstacle = max(config.min_speed_fraction, math.tanh(max(clearance, 0.0) / config.slow_clearance))
    near_goal = math.tanh(goal_distance / config.slow_goal_distance)
    weak_field = math.tanh(field_norm / config.field_speed_scale)
    return config.v_max * near_obstacle * near_goal * weak_field


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class UnicycleController:
    """Turn towards the field with a bounded rate; stop and turn on the spot when the error is large.

    When the field points behind the robot (within ``turn_in_place_angle`` of
    straight back) although the path (the attraction) lies ahead, something
    pushes it back: with ``reverse_speed`` > 0 it backs away straight,
    instead of standing in the way.
    """

    kinematics = "unicycle"

    def __init__(self, config: ControllerConfig | None = None):
        self.config = config or ControllerConfig()

    def command(self, field: Sequence[float], attraction: Sequence[float], yaw: float,
                clearance: float, goal_distance: float) -> UnicycleCommand:
        """The command following the total ``field`` (fx, fy) from heading ``yaw`` (rad, ``map``)."""
        cfg = self.config
        if goal_distance <= cfg.goal_tolerance:
            return UnicycleCommand(0.0, 0.0)
        fx, fy = field
        error = _wrap(math.atan2(fy, fx) - yaw)
        if abs(error) <= cfg.turn_in_place_angle:
            v = speed_limit(cfg, math.hypot(fx, fy), clearance, goal_distance) * math.cos(error)
            return UnicycleCommand(v, _bounded(cfg, error))
        path_error = _wrap(math.atan2(attraction[1], attraction[0]) - yaw)
        # backs away only when the field points well behind: just past sideways, backing is too slow to help and
        # the robot would stand still instead of turning
        behind = abs(error) >= math.pi - cfg.turn_in_place_angle
        if cfg.reverse_speed > 0.0 and behind and abs(path_error) <= cfg.turn_in_place_angle:
            # no clearance slow-down: backing away is how the robot gains clearance
            speed = cfg.v_max * math.tanh(math.hypot(fx, fy) / cfg.field_speed_scale) * -math.cos(error)
            # straight back: turning while backing let crossing movers catch the robot more often (measured)
            return UnicycleCommand(-min(cfg.reverse_speed, speed), 0.0)
        return UnicycleCommand(0.0, _bounded(cfg, error))


def _bounded(cfg: ControllerConfig, error: float) -> float:
    return max(-cfg.w_max, min(cfg.w_max, cfg.heading_gain * error))


class HolonomicController:
    """Move along the field direction at the allowed speed."""

    kinematics = "holonomic"

    def __init__(self, config: ControllerConfig | None = None):
        self.config = config or ControllerConfig()

    def command(self, field: Sequence[float], attraction: Sequence[float], yaw: float,
                clearance: float, goal_distance: float) -> HolonomicCommand:
        """The velocity following the total ``field``; ``attraction`` and ``yaw`` are unused."""
        cfg = self.config
        fx, fy = field
        norm = math.hypot(fx, fy)
        if goal_distance <= cfg.goal_tolerance or norm < 1e-12:
            return HolonomicCommand(0.0, 0.0)
        speed = speed_limit(cfg, norm, clearance, goal_distance)
        return HolonomicCommand(speed * fx / norm, speed * fy / norm)


Controller = UnicycleController | HolonomicController
