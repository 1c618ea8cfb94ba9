"""The paper's evaluation cases (one ~0.7 m object, sensors static unless said), made scoreable.

Sensors sit at the origin facing +x in a 16 m x 16 m room; the robot holds
still (or, in ``moving_sensor``, drives forward at 0.5 m/s) and ignores the
actions. Case geometry, with ``speed`` in m/s:

- ``toward``: from 5 m ahead straight at the sensors, stopping 1 m away;
  ``away``: the reverse.
- ``meeting`` / ``overtaking``: along a line 1 m to the left, from 4 m ahead
  to 4 m behind / from behind to ahead.
- ``crossing``: right to left across the view, ``distance`` m ahead, from
  y = -4 to y = 4.
- ``diagonal``: through the point 3 m ahead at ``angle`` deg to the forward
  axis, moving right to left and away, 8 m long.
- ``arc``: a convex arc 3 m from the sensors, from -60 to 60 deg.
- ``moving_sensor``: sensors from (-2, 0) forward at 0.5 m/s; the object
  crosses 2 m ahead of the sensors' start at 1 m/s.
- ``stop`` / ``start`` / ``reverse`` / ``turn``: crossing 3 m ahead; at the
  view's centre the object stops, starts after 2 s still, turns back, or
  turns 90 deg away from the sensors.

Each case takes ``shape``: the paper's 0.7 m ``circle`` (default), a
``box``, or a ``person`` walking on two legs along the same path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from mof_env.behaviours import Arc, Behaviour, Script, Straight
from mof_env.maps import StaticMap
from mof_env.obstacles import SHAPES, ObstacleSpec, Shape
from mof_env.scenarios import Layout
from detector.validation import check_choice, check_number

CaseName = Literal[
    "toward", "away", "meeting", "overtaking", "crossing", "diagonal", "arc", "moving_sensor",
    "stop", "start", "reverse", "turn",
]
CASES: tuple[str, ...] = CaseName.__args__  # type: ignore[attr-defined]
ROOM_HALF_SIZE = 8.0


@dataclass(frozen=True)
class PaperCaseParams:
    """Which case, and its speed (m/s), crossing distance (m) and diagonal angle (deg)."""

    case: CaseName = "crossing"
    speed: float = 1.0
    distance: float = 2.0
    angle: float = 30.0
    shape: Shape = "circle"

    def __post_init__(self) -> None:
        check_choice("scenario_params.case", self.case, CASES)
        check_number("scenario_params.speed", self.speed, 0.0, 10.0, low_open=True)
        check_number("scenario_params.distance", self.distance, 0.8, ROOM_HALF_SIZE - 1.0)
        check_number("scenario_params.angle", self.angle, 5.0, 90.0)
        check_choice("scenario_params.shape", self.shape, SHAPES)


def case_behaviour(params: PaperCaseParams) -> Behaviour:
    """The object's motion in one case."""
    v, case = params.speed, params.case
    if case == "toward":
        return Straight((5.0, 0.0), (-v, 0.0), 0.0, 4.0 / v)
    if case == "away":
        return Straight((1.0, 0.0), (v, 0.0), 0.0, 4.0 / v)
    if case == "meeting":
        return Straight((4.0, 1.0), (-v, 0.0), 0.0, 8.0 / v)
    if case == "overtaking":
        return Straight((-4.0, 1.0), (v, 0.0), 0.0, 8.0 / v)
    if case == "crossing":
        return Straight((params.distance, -4.0), (0.0, v), 0.0, 8.0 / v)
    if case == "diagonal":
        a = math.radians(params.angle)
        direction = np.array([math.cos(a), math.sin(a)])
        start = np.array([3.0, 0.0]) - 4.0 * direction
        return Straight((float(start[0]), float(start[1])), tuple((v * direction).tolist()), 0.0, 8.0 / v)
    if case == "arc":
        radius = 3.0
        return Arc((0.0, 0.0), radius, -math.pi / 3, v, duration=radius * (2 * math.pi / 3) / v)
    if case == "moving_sensor":
        return Straight((2.0, -4.0), (0.0, 1.0), 0.0, 8.0)
    to_centre = 3.0 / v
    steps = {
        "stop": ((to_centre, v, 0.0),),
        "start": ((2.0, 0.0, 0.0), (3.0 / v, v, 0.0)),
        "reverse": ((to_centre, v, 0.0), (to_centre, v, math.pi)),
        "turn": ((to_centre, v, 0.0), (3.0 / v, v, -math.pi / 2)),
    }[case]
    start = (3.0, 0.0) if case == "start" else (3.0, -3.0)
    return Script(start, math.pi / 2, steps)


class PaperCase:
    """One of the paper's evaluation cases (the ``case`` parameter)."""

    params_type = PaperCaseParams
    env_defaults: ClassVar[dict[str, Any]] = {
        "time_limit": 20.0,
        "camera": {"enabled": True},
        "terminate_on_collision": False,
    }

    def layout(self, params: PaperCaseParams, rng: np.random.Generator, robot_radius: float, horizon: float) -> Layout:
        h = ROOM_HALF_SIZE
        static_map = StaticMap.rectangle(-h, -h, h, h, name="paper_room")
        moving = params.case == "moving_sensor"
        robot_pose = (-2.0, 0.0, 0.0) if moving else (0.0, 0.0, 0.0)
        spec = ObstacleSpec(case_behaviour(params), shape=params.shape)
        return Layout(
            static_map, robot_pose, goal=(-h + 1.0, -h + 1.0), obstacles=(spec,),
            robot_command=(0.5, 0.0) if moving else (0.0, 0.0),
        )


__all__ = ["CASES", "CaseName", "PaperCase", "PaperCaseParams", "case_behaviour"]
