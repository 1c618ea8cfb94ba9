"""People who walk routes through a map, avoid each other with ORCA (``pyrvo``) and notice the robot as people do.

An attentive person notices the robot once it is within ``attention_distance``,
inside their field of view and not hidden behind a wall, and reacts
``reaction_time`` later: from then on they avoid it as one more walker
(ORCA's reciprocal avoidance). Before that, and always for an inattentive
person, they walk as if it were not there. Two ORCA simulations run side by
side, one with the robot as an agent and one without; every step each person
takes their next position from the one matching their awareness, and both
are brought to the same state again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from detector.validation import check_bool, check_number
from mof_env.maps import StaticMap
from mof_env.obstacles import PersonCrowdSpec

WAYPOINT_REACH = 0.4
"""A walker heads for the next point of their route once this close to the current one (m)."""
FORGET_MARGIN = 1.0
"""A person forgets the robot once it is this much farther than their attention distance (m)."""
GIVE_WAY_DISTANCE = 1.5
"""A person who avoids the robot and finds it standing in their way this close (m) backs away from it to let it
pass, as people do at a door, instead of waiting face to face."""
ROBOT_BERTH = 0.3
"""Gap (m) a person who avoids the robot keeps from it: people give a machine more room than each other."""


@dataclass(frozen=True)
class SocialCrowdSpec(PersonCrowdSpec):
    """Persons walking ``routes`` back and forth, staying ``pauses`` at each end (a route of one point: standing
    there), each attentive or not.

    ``starts`` must be the routes' first points and ``goals`` their last
    ones; ``blind_to_robot`` follows from ``attentive`` (blind when nobody is).
    """

    routes: tuple[tuple[tuple[float, float], ...], ...] = ()
    speeds: tuple[float, ...] = ()
    """Walking speed of each person (m/s)."""
    pauses: tuple[float, ...] = ()
    """Time (s) each person stays at either end of their route before walking back."""
    attentive: tuple[bool, ...] = ()
    """Whether each person notices the robot at all."""
    facing: tuple[float, ...] = ()
    """Each person's heading (rad, ``map``) before they first move: where a standing person looks."""
    reaction_time: float = 0.5
    """Time (s) from noticing the robot to avoiding it."""
    attention_distance: float = 4.0
    """Distance (m) within which an attentive person notices the robot in their field of view."""
    field_of_view: float = math.radians(200.0)
    """Angle (rad) of a person's field of view, centred on their heading."""

    def __post_init__(self) -> None:
        super().__post_init__()
        n = len(self.starts)
        for name in ("routes", "speeds", "pauses", "attentive", "facing"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"crowd.{name} must have one entry per person ({n}), got {len(getattr(self, name))}")
        for i, route in enumerate(self.routes):
            points = np.asarray(route, dtype=float)
            if points.ndim != 2 or points.shape[1] != 2 or len(points) == 0 or not np.isfinite(points).all():
                raise ValueError(f"crowd.routes[{i}] must be one or more finite (x, y) points, got {route!r}")
            if not (np.allclose(points[0], self.starts[i]) and np.allclose(points[-1], self.goals[i])):
                raise ValueError(f"crowd.routes[{i}] must start at starts[{i}] and end at goals[{i}]")
        for i, speed in enumerate(self.speeds):
            check_number(f"crowd.speeds[{i}]", speed, 0.0, 10.0, low_open=True)
        for i, pause in enumerate(self.pauses):
            check_number(f"crowd.pauses[{i}]", pause, 0.0, 3600.0)
        for i, flag in enumerate(self.attentive):
            check_bool(f"crowd.attentive[{i}]", flag)
        for i, heading in enumerate(self.facing):
            check_number(f"crowd.facing[{i}]", heading, -2 * math.pi, 2 * math.pi)
        check_number("crowd.reaction_time", self.reaction_time, 0.0, 10.0)
        check_number("crowd.attention_distance", self.attention_distance, 0.0, 100.0, low_open=True)
        check_number("crowd.field_of_view", self.field_of_view, 0.0, 2 * math.pi, low_open=True)
        object.__setattr__(self, "blind_to_robot", not any(self.attentive))

    def reacts(self, member: int) -> bool:
        """Whether crowd member ``member`` can notice and avoid the robot."""
        return bool(self.attentive[member])

    def simulation(self, dt: float, static_map: StaticMap, robot_radius: float) -> SocialCrowd:
        """The running simulation of these people, stepped every ``dt`` (s)."""
        return SocialCrowd(self, dt, static_map, robot_radius)


def _simulator(spec: SocialCrowdSpec, dt: float, static_map: StaticMap) -> Any:
    """An ORCA simulator holding the map's walls and polygons and one agent per person, at their starts."""
    import pyrvo

    sim = pyrvo.RVOSimulator(dt, spec.neighbor_dist, spec.max_neighbors, spec.time_horizon, spec.time_horizon_obst,
                             spec.radius, spec.preferred_speed)
    for wall in static_map.walls:
        sim.add_obstacle([tuple(wall[0]), tuple(wall[1])])
    for polygon in static_map.polygons:
        sim.add_obstacle([tuple(p) for p in polygon])
    sim.process_obstacles()
    for (x, y), speed in zip(spec.starts, spec.speeds):
        agent = sim.add_agent((float(x), float(y)))
        sim.set_agent_max_speed(agent, float(speed))
    return sim


class SocialCrowd:
    """The running people of one :class:`SocialCrowdSpec`, stepped with the physics clock (as :class:`Crowd`)."""

    def __init__(self, spec: SocialCrowdSpec, dt: float, static_map: StaticMap, robot_radius: float) -> None:
        self.spec = spec
        self.dt = dt
        self.time = 0.0
        self._aware_sim = _simulator(spec, dt, static_map)
        self._blind_sim = _simulator(spec, dt, static_map)
        self._robot_agent = self._aware_sim.add_agent(
            (0.0, 0.0), spec.neighbor_dist, spec.max_neighbors, spec.time_horizon, spec.time_horizon_obst,
            robot_radius + ROBOT_BERTH, 10.0,
        )
        self._routes = [np.asarray(route, dtype=float) for route in spec.routes]
        self._lengths = np.array([len(route) for route in self._routes])
        self._waypoint = np.zeros(len(spec), dtype=np.intp)
        self._direction = np.ones(len(spec), dtype=np.intp)
        self._speeds = np.asarray(spec.speeds, dtype=float)
        self._resume_at = np.zeros(len(spec))
        """When each person sets off again from the end of their route (s)."""
        self._attentive = np.asarray(spec.attentive, dtype=bool)
        self.positions = np.array(spec.starts, dtype=float)
        self.previous = self.positions.copy()
        self.velocities = np.zeros_like(self.positions)
        self.headings = np.asarray(spec.facing, dtype=float).copy()
        self.noticed_at = np.full(len(spec), math.inf)
        """When each person noticed the robot (s; inf: they have not, or forgot it)."""

    @property
    def goals(self) -> np.ndarray:
        """Each person's current target point (N, 2)."""
        return np.array([route[i] for route, i in zip(self._routes, self._waypoint.tolist())])

    @property
    def aware(self) -> np.ndarray:
        """Whether each person avoids the robot now: noticed at least ``reaction_time`` ago (N,)."""
        return self.time - self.noticed_at >= self.spec.reaction_time

    def _notice(self, robot: np.ndarray) -> None:
        """Start the reaction clock of attentive people who see the robot; forget it once it is well away."""
        spec = self.spec
        offset = robot - self.positions
        distance = np.hypot(offset[:, 0], offset[:, 1])
        bearing = np.arctan2(offset[:, 1], offset[:, 0]) - self.headings
        in_view = np.abs((bearing + math.pi) % (2 * math.pi) - math.pi) <= 0.5 * spec.field_of_view
        looking = self._attentive & np.isinf(self.noticed_at) & (distance <= spec.attention_distance) & in_view
        target = (float(robot[0]), float(robot[1]))
        for i in np.flatnonzero(looking).tolist():
            if self._blind_sim.query_visibility((float(self.positions[i, 0]), float(self.positions[i, 1])), target):
                self.noticed_at[i] = self.time
        self.noticed_at[distance > spec.attention_distance + FORGET_MARGIN] = math.inf

    def _preferred_velocities(self) -> np.ndarray:
        """Towards each person's current route point at their speed; within a second of a route's end (or of a
        standing person's spot) slowing down onto it, and staying there for their pause."""
        for i, route in enumerate(self._routes):
            if (len(route) > 1 and self.time >= self._resume_at[i]
                    and math.dist(self.positions[i], route[self._waypoint[i]]) < WAYPOINT_REACH):
                if 0 <= self._waypoint[i] + self._direction[i] < len(route):
                    self._waypoint[i] += self._direction[i]
                else:   # at an end: stay, then walk back
                    self._direction[i] = -self._direction[i]
                    self._resume_at[i] = self.time + self.spec.pauses[i]
        to_goal = self.goals - self.positions
        distance = np.hypot(to_goal[:, 0], to_goal[:, 1])
        at_end = (self._waypoint == 0) | (self._waypoint == self._lengths - 1)
        slowing = at_end & (distance <= self._speeds)
        scale = np.where(slowing, 1.0, self._speeds / np.maximum(distance, 1e-12))
        return to_goal * scale[:, None]

    def _give_way(self, preferred: np.ndarray, robot: np.ndarray) -> np.ndarray:
        """``preferred`` velocities with people who avoid the robot, and are held up by it, backing away from it."""
        away = self.positions - robot
        distance = np.maximum(np.hypot(away[:, 0], away[:, 1]), 1e-9)
        held_up = np.hypot(self.velocities[:, 0], self.velocities[:, 1]) < 0.2
        in_the_way = (preferred * away).sum(axis=1) < 0.0      # the robot is where they want to go
        backing = self.aware & held_up & in_the_way & (distance < GIVE_WAY_DISTANCE)
        step_back = away * (0.5 * self._speeds / distance)[:, None]
        return np.where(backing[:, None], step_back, preferred)

    def step(self, robot_position: tuple[float, float], robot_velocity: tuple[float, float]) -> None:
        """Advance the people by one physics step, the robot at ``robot_position`` moving at ``robot_velocity``."""
        robot = np.asarray(robot_position, dtype=float)
        self._notice(robot)
        aware, blind = self._aware_sim, self._blind_sim
        aware.set_agent_position(self._robot_agent, robot_position)
        aware.set_agent_velocity(self._robot_agent, robot_velocity)
        aware.set_agent_pref_velocity(self._robot_agent, robot_velocity)
        preferred = self._preferred_velocities()
        for i, (vx, vy) in enumerate(self._give_way(preferred, robot).tolist()):
            aware.set_agent_pref_velocity(i, (vx, vy))
            blind.set_agent_pref_velocity(i, (vx, vy))
        aware.do_step()
        blind.do_step()
        self.previous = self.positions
        positions = np.empty_like(self.positions)
        for i, sees in enumerate(self.aware.tolist()):
            source, other = (aware, blind) if sees else (blind, aware)
            p, v = source.get_agent_position(i), source.get_agent_velocity(i)
            positions[i] = (p.x, p.y)
            other.set_agent_position(i, (p.x, p.y))
            other.set_agent_velocity(i, (v.x, v.y))
        self.time += self.dt
        self.velocities = (positions - self.previous) / self.dt
        self.positions = positions
        moving = np.hypot(self.velocities[:, 0], self.velocities[:, 1]) > 0.05
        self.headings = np.where(moving, np.arctan2(self.velocities[:, 1], self.velocities[:, 0]), self.headings)

    def positions_at(self, fraction: float) -> np.ndarray:
        """Positions a ``fraction`` (0..1) of the way through the last step."""
        return self.previous + fraction * (self.positions - self.previous)


__all__ = ["FORGET_MARGIN", "GIVE_WAY_DISTANCE", "ROBOT_BERTH", "SocialCrowd", "SocialCrowdSpec", "WAYPOINT_REACH"]
