"""CrowdNav's circle crossing (Chen et al., ICRA 2019; its simulator CrowdSim), same geometry and speeds.

Humans (radius 0.3 m, preferred speed 1 m/s) start on a circle of radius
4 m with CrowdSim's position noise and walk to the opposite point, driven by
ORCA, blind to the robot by default (the "invisible" setting). The
holonomic robot (radius 0.3 m, 1 m/s) goes from (0, -4) to (0, 4); time
step 0.25 s, time limit 25 s, reward as CrowdSim's (success 1, collision
-0.25, discomfort below 0.2 m at 0.5 per metre-second). CrowdSim has no
walls; a square far outside the lidar's reach stands in for open space.
Humans are CrowdSim's discs by default; ``humans="persons"`` gives them two
legs (torso radius ``human_radius``) for the lidar.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mof_env.crowd import CrowdSpec
from mof_env.maps import StaticMap
from mof_env.obstacles import PersonCrowdSpec
from mof_env.scenarios import Layout
from detector.validation import check_bool, check_choice, check_int, check_number

HUMAN_KINDS = ("discs", "persons")

OPEN_SPACE_HALF_SIZE = 14.0


@dataclass(frozen=True)
class CircleCrossingParams:
    """CrowdSim's circle-crossing settings."""

    n_humans: int = 5
    circle_radius: float = 4.0
    human_radius: float = 0.3
    preferred_speed: float = 1.0
    discomfort_dist: float = 0.2
    blind_to_robot: bool = True
    humans: str = "discs"
    """``discs`` (CrowdSim's) or ``persons`` on two legs."""

    def __post_init__(self) -> None:
        check_choice("scenario_params.humans", self.humans, HUMAN_KINDS)
        check_int("scenario_params.n_humans", self.n_humans, 1, 100)
        check_number("scenario_params.circle_radius", self.circle_radius, 1.0, OPEN_SPACE_HALF_SIZE - 6.0)
        check_number("scenario_params.human_radius", self.human_radius, 0.05, 2.0)
        check_number("scenario_params.preferred_speed", self.preferred_speed, 0.0, 5.0, low_open=True)
        check_number("scenario_params.discomfort_dist", self.discomfort_dist, 0.0, 5.0)
        check_bool("scenario_params.blind_to_robot", self.blind_to_robot)


def circle_crossing_humans(
    params: CircleCrossingParams, rng: np.random.Generator, robot_start: np.ndarray, robot_goal: np.ndarray,
    robot_radius: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Starts and goals (N, 2) placed as CrowdSim's ``generate_circle_crossing_human``."""
    starts: list[np.ndarray] = []
    goals: list[np.ndarray] = []
    for _ in range(params.n_humans):
        for _attempt in range(10_000):
            angle = rng.random() * 2 * math.pi
            noise = (rng.random(2) - 0.5) * params.preferred_speed
            p = params.circle_radius * np.array([math.cos(angle), math.sin(angle)]) + noise
            gap = params.human_radius + params.discomfort_dist
            others = [(s, g, params.human_radius) for s, g in zip(starts, goals)]
            others.append((robot_start, robot_goal, robot_radius))
            if all(np.hypot(*(p - s)) >= gap + r and np.hypot(*(p - g)) >= gap + r for s, g, r in others):
                break
        else:
            raise ValueError(f"cannot place {params.n_humans} humans on a circle of radius {params.circle_radius} m")
        starts.append(p)
        goals.append(-p)
    return np.array(starts), np.array(goals)


class CircleCrossing:
    """CrowdNav circle crossing with ORCA humans."""

    params_type = CircleCrossingParams
    env_defaults: ClassVar[dict[str, Any]] = {
        "control_dt": 0.25,
        "time_limit": 25.0,
        "goal_tolerance": 0.3,
        "robot": {"radius": 0.3, "kinematics": "holonomic", "max_speed": 1.0, "max_acceleration": 1000.0},
        "reward": {"success": 1.0, "collision": -0.25, "progress": 0.0, "proximity": 0.5, "safety_distance": 0.2},
    }

    def layout(self, params: CircleCrossingParams, rng: np.random.Generator, robot_radius: float, horizon: float) -> Layout:
        h = OPEN_SPACE_HALF_SIZE
        static_map = StaticMap.rectangle(-h, -h, h, h, name="open_space")
        r = params.circle_radius
        start, goal = np.array([0.0, -r]), np.array([0.0, r])
        starts, goals = circle_crossing_humans(params, rng, start, goal, robot_radius)
        spec = PersonCrowdSpec if params.humans == "persons" else CrowdSpec
        crowd = spec(
            starts=tuple(map(tuple, starts.tolist())), goals=tuple(map(tuple, goals.tolist())),
            radius=params.human_radius, preferred_speed=params.preferred_speed,
            blind_to_robot=params.blind_to_robot,
        )
        return Layout(static_map, (0.0, -r, math.pi / 2), (0.0, r), crowd=crowd)


__all__ = ["CircleCrossing", "CircleCrossingParams", "HUMAN_KINDS", "circle_crossing_humans"]
