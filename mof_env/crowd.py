"""A crowd whose members avoid each other (and optionally the robot) with ORCA, through ``pyrvo``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mof_env.maps import StaticMap
from detector.validation import check_bool, check_choice, check_int, check_number

GoalMode = Literal["stop", "return"]


@dataclass(frozen=True)
class CrowdSpec:
    """Crowd members (circles) walking from ``starts`` to ``goals`` (N, 2), ORCA settings as in CrowdSim."""

    starts: tuple[tuple[float, float], ...]
    goals: tuple[tuple[float, float], ...]
    radius: float = 0.3
    preferred_speed: float = 1.0
    height: float = 1.7
    blind_to_robot: bool = True
    """True: members ignore the robot (CrowdNav's "invisible" setting)."""
    at_goal: GoalMode = "stop"
    """``stop`` at the goal, or ``return`` to walk back and forth."""
    neighbor_dist: float = 10.0
    max_neighbors: int = 10
    time_horizon: float = 5.0
    time_horizon_obst: float = 5.0
    orca_period: float | None = None
    """Time (s) between two ORCA decisions, a whole number of physics steps (rounded, at least one); between
    decisions members walk straight at the decided velocities. None: once per control step (the env sets it);
    0: every physics step (ORCA's cost times the substeps per control step)."""

    def __post_init__(self) -> None:
        if len(self.starts) != len(self.goals) or not self.starts:
            raise ValueError(f"CrowdSpec needs as many goals as starts (at least one), got {len(self.starts)} and {len(self.goals)}")
        for name in ("starts", "goals"):
            array = np.asarray(getattr(self, name), dtype=float)
            if array.shape != (len(self.starts), 2) or not np.all(np.isfinite(array)):
                raise ValueError(f"CrowdSpec.{name} must be finite (x, y) pairs, got shape {array.shape}")
        check_number("crowd.radius", self.radius, 0.0, 5.0, low_open=True)
        check_number("crowd.preferred_speed", self.preferred_speed, 0.0, 10.0, low_open=True)
        check_number("crowd.height", self.height, 0.0, 10.0, low_open=True)
        check_bool("crowd.blind_to_robot", self.blind_to_robot)
        check_choice("crowd.at_goal", self.at_goal, ("stop", "return"))
        check_number("crowd.neighbor_dist", self.neighbor_dist, 0.0, math.inf, low_open=True)
        check_int("crowd.max_neighbors", self.max_neighbors, 1, 1000)
        check_number("crowd.time_horizon", self.time_horizon, 0.0, math.inf, low_open=True)
        check_number("crowd.time_horizon_obst", self.time_horizon_obst, 0.0, math.inf, low_open=True)
        if self.orca_period is not None:
            check_number("crowd.orca_period", self.orca_period, 0.0, 1000.0)

    def __len__(self) -> int:
        return len(self.starts)

    def simulation(self, dt: float, static_map: StaticMap, robot_radius: float) -> Crowd:
        """The running simulation of this crowd, stepped every ``dt`` (s)."""
        return Crowd(self, dt, static_map, robot_radius)


class Crowd:
    """The running ORCA simulation of one :class:`CrowdSpec`, stepped with the physics clock.

    ORCA decides every ``every`` physics steps (:attr:`CrowdSpec.orca_period`),
    one step of its own of ``every * dt``; the physics steps in between move
    the members along a straight line to where that decision takes them.
    """

    def __init__(self, spec: CrowdSpec, dt: float, static_map: StaticMap, robot_radius: float) -> None:
        import pyrvo

        self.spec = spec
        self.dt = dt
        self.every = max(1, round(spec.orca_period / dt)) if spec.orca_period else 1
        """Physics steps per ORCA decision."""
        self.sim = pyrvo.RVOSimulator(
            dt * self.every, spec.neighbor_dist, spec.max_neighbors, spec.time_horizon, spec.time_horizon_obst,
            spec.radius, spec.preferred_speed,
        )
        for wall in static_map.walls:
            self.sim.add_obstacle([tuple(wall[0]), tuple(wall[1])])
        for polygon in static_map.polygons:
            self.sim.add_obstacle([tuple(p) for p in polygon])
        self.sim.process_obstacles()
        self.positions = np.array(spec.starts, dtype=float)
        self.previous = self.positions.copy()
        self.velocities = np.zeros_like(self.positions)
        self.goals = np.array(spec.goals, dtype=float)
        self.other_ends = self.positions.copy()
        for p in self.positions:
            self.sim.add_agent((float(p[0]), float(p[1])))
        self.robot_agent: int | None = None
        if not spec.blind_to_robot:
            self.robot_agent = self.sim.add_agent(
                (0.0, 0.0), spec.neighbor_dist, spec.max_neighbors, spec.time_horizon,
                spec.time_horizon_obst, robot_radius, spec.preferred_speed,
            )
        self._steps = 0
        self._decided_from = self.positions
        self._decided_to = self.positions

    def step(self, robot_position: tuple[float, float], robot_velocity: tuple[float, float]) -> None:
        """Advance the crowd by one physics step (deciding with ORCA first when a decision is due)."""
        if self._steps % self.every == 0:
            self._decided_from, self._decided_to = self.positions, self._decide(robot_position, robot_velocity)
        self._steps += 1
        done = (self._steps - 1) % self.every + 1
        if done == self.every:
            positions = self._decided_to
        else:
            positions = self._decided_from + (done / self.every) * (self._decided_to - self._decided_from)
        self.previous = self.positions
        self.velocities = (positions - self.previous) / self.dt
        self.positions = positions

    def _decide(self, robot_position: tuple[float, float], robot_velocity: tuple[float, float]) -> np.ndarray:
        """One ORCA step from the members' positions now: where they are at its end."""
        spec, sim = self.spec, self.sim
        if self.robot_agent is not None:
            sim.set_agent_position(self.robot_agent, robot_position)
            sim.set_agent_velocity(self.robot_agent, robot_velocity)
            sim.set_agent_pref_velocity(self.robot_agent, robot_velocity)
        to_goal = self.goals - self.positions
        distance = np.hypot(to_goal[:, 0], to_goal[:, 1])
        if spec.at_goal == "return":
            arrived = distance < spec.radius
            self.goals[arrived], self.other_ends[arrived] = self.other_ends[arrived], self.goals[arrived].copy()
            to_goal = self.goals - self.positions
            distance = np.hypot(to_goal[:, 0], to_goal[:, 1])
        # As CrowdSim: full preferred speed until within one second of the goal, then slow down onto it.
        scale = np.where(distance > spec.preferred_speed, spec.preferred_speed / np.maximum(distance, 1e-12), 1.0)
        preferred = to_goal * scale[:, None]
        for i, (vx, vy) in enumerate(preferred.tolist()):
            sim.set_agent_pref_velocity(i, (vx, vy))
        sim.do_step()
        positions = np.empty_like(self.positions)
        for i in range(len(positions)):
            p = sim.get_agent_position(i)
            positions[i] = (p.x, p.y)
        return positions

    def positions_at(self, fraction: float) -> np.ndarray:
        """Positions a ``fraction`` (0..1) of the way through the last physics step."""
        return self.previous + fraction * (self.positions - self.previous)


__all__ = ["Crowd", "CrowdSpec", "GoalMode"]
