"""An office that behaves like one: a floor plan read as a ROS map, people walking between rooms and standing in
groups, who notice the robot and make way for it (:mod:`mof_env.social`).

The floor plan (``floor_plans/office.yaml`` + ``.pgm``, a ``map_server``
map) holds a corridor along y = 0, four rooms north of it and three south,
each entered through doors of :data:`DOOR_WIDTH`, and furniture. The
constants below say where its rooms, corridor and doors are: what an
occupancy image cannot, and what the people's routes need. The robot goes
from one room to another; walkers go from room to room through the doors
and back; groups stand talking in rooms or by the corridor wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any, ClassVar

import numpy as np

from detector.validation import check_int, check_number
from mof_env.behaviours import MAX_PAUSE, MAX_SPEED, check_range, free_points
from mof_env.maps import StaticMap, load_ros_map
from mof_env.obstacles import TORSO_RADIUS
from mof_env.scenarios import Layout
from mof_env.social import SocialCrowdSpec

Region = tuple[float, float, float, float]

FLOOR_PLAN = "office.yaml"
"""The floor plan's ROS map, in the package's ``floor_plans`` folder."""
ROOMS: dict[str, Region] = {
    "north_1": (-12.0, 1.2, -6.05, 7.0), "north_2": (-5.95, 1.2, -0.05, 7.0),
    "north_3": (0.05, 1.2, 5.95, 7.0), "north_4": (6.05, 1.2, 12.0, 7.0),
    "south_1": (-12.0, -7.0, -4.05, -1.2), "south_2": (-3.95, -7.0, 3.95, -1.2),
    "south_3": (4.05, -7.0, 12.0, -1.2),
}
"""Each room's inside, (xmin, ymin, xmax, ymax) in ``map`` (m)."""
CORRIDOR: Region = (-12.0, -1.05, 12.0, 1.05)
"""The corridor's inside (m): 2.1 m wide."""
CORRIDOR_WALL = 1.2
"""The corridor's walls run along y = +-1.05 .. +-1.2 (m)."""
DOOR_WIDTH = 1.2
"""Width of every door (m)."""
DOORS: dict[str, tuple[float, ...]] = {
    "north_1": (-9.0,), "north_2": (-3.0,), "north_3": (3.0,), "north_4": (9.0,),
    "south_1": (-8.0,), "south_2": (-1.5, 1.5), "south_3": (8.0,),
}
"""The x of the centre of each room's doors (m) in the corridor wall on the room's side."""
DOOR_CLEARANCE = 0.05
"""Gap (m) the robot needs on each side to pass a door."""
AREA_PER_PERSON = 4.0
"""Floor (m^2) one person needs: more people than the floor holds at this density do not fit."""
_FLOOR_AREA = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in (*ROOMS.values(), CORRIDOR))
MAX_PEOPLE = int(_FLOOR_AREA // AREA_PER_PERSON)
"""Most people the office holds."""
GROUP_RADIUS = 0.45
"""People standing in a group stand this far from its centre (m), facing it."""
WALL_SPOTS: tuple[Region, Region] = ((-11.0, 0.5, 9.0, 0.6), (-11.0, -0.6, 9.0, -0.5))
"""Where a row of people stands talking by a corridor wall (its first person's centre), leaving 1.4 m to pass."""
DOOR_BERTH = 1.0
"""Groups stand at least this far (m) from a door's way through."""
GOAL_CLEARANCE = 0.6
"""The robot starts and ends this far (m) from walls and furniture (edge to edge): at a desk, not against it."""
ROUTE_INSET = 0.8
"""Walkers pass a door through points this far (m) either side of it."""
LANE_OFFSET = 0.4
"""Walkers keep this far (m) to the right of the corridor's middle."""


@lru_cache(maxsize=1)
def office_floor_plan() -> StaticMap:
    """The office's floor plan: its ROS map read once."""
    with resources.as_file(resources.files("mof_env") / "floor_plans" / FLOOR_PLAN) as path:
        return load_ros_map(path)


def largest_robot_radius() -> float:
    """The largest robot radius (m) that passes the office's doors with :data:`DOOR_CLEARANCE` either side."""
    return DOOR_WIDTH / 2 - DOOR_CLEARANCE


def room_interior(room: str) -> Region:
    """Where in ``room`` people and the robot start and end: its inside, but out of its doorways."""
    x0, y0, x1, y1 = ROOMS[room]
    if _side(room) > 0:
        return (x0, y0 + ROUTE_INSET, x1, y1)
    return (x0, y0, x1, y1 - ROUTE_INSET)


def _side(room: str) -> float:
    """+1 for a room north of the corridor, -1 south."""
    return 1.0 if room.startswith("north") else -1.0


def _inside_door(room: str, door_x: float) -> tuple[float, float]:
    """The point of ``room`` a walker passes :data:`ROUTE_INSET` before (or after) its door at ``door_x``."""
    return (door_x, _side(room) * (CORRIDOR_WALL + ROUTE_INSET))


def walker_route(start_room: str, start: np.ndarray, end_room: str, end: np.ndarray,
                 rng: np.random.Generator) -> tuple[tuple[float, float], ...]:
    """A route from ``start`` in ``start_room`` through a door of each room to ``end`` in ``end_room``, keeping
    to the right in the corridor."""
    out_x = float(rng.choice(DOORS[start_room]))
    in_x = float(rng.choice(DOORS[end_room]))
    lane = -LANE_OFFSET if in_x > out_x else LANE_OFFSET
    points = [tuple(start.tolist()), _inside_door(start_room, out_x), (out_x, lane), (in_x, lane),
              _inside_door(end_room, in_x), tuple(end.tolist())]
    return tuple((float(x), float(y)) for x, y in points)


@dataclass(frozen=True)
class OfficePeopleParams:
    """People walking between the office's rooms and standing in groups; how closely they watch for the robot."""

    n_walkers: int = 6
    n_groups: int = 2
    group_size: tuple[int, int] = (2, 3)
    """(min, max) people per group."""
    speed: tuple[float, float] = (0.8, 1.3)
    """(min, max) walking speed (m/s, in (0, 10]) drawn per walker; a single number is a fixed speed."""
    pause: tuple[float, float] = (5.0, 30.0)
    """(min, max) time (s, in [0, 3600]) a walker stays in a room before walking back, drawn per walker."""
    inattentive_share: float = 0.0
    """Share of the people (0..1) who never notice the robot; 1: the blind crowd, a stress test."""
    reaction_time: float = 0.5
    """Time (s, 0..10) from noticing the robot to making way for it."""
    attention_distance: float = 4.0
    """Distance (m, (0, 100]) within which an attentive person notices the robot in their field of view."""

    def __post_init__(self) -> None:
        check_int("scenario_params.n_walkers", self.n_walkers, 0, MAX_PEOPLE)
        check_int("scenario_params.n_groups", self.n_groups, 0, MAX_PEOPLE)
        if not (isinstance(self.group_size, (tuple, list)) and len(self.group_size) == 2):
            raise ValueError(f"scenario_params.group_size must be (min, max) people, got {self.group_size!r}")
        check_int("scenario_params.group_size[0]", self.group_size[0], 2, 8)
        check_int("scenario_params.group_size[1]", self.group_size[1], self.group_size[0], 8)
        object.__setattr__(self, "group_size", (int(self.group_size[0]), int(self.group_size[1])))
        object.__setattr__(self, "speed", check_range("scenario_params.speed", self.speed, 0.0, MAX_SPEED,
                                                      low_open=True))
        object.__setattr__(self, "pause", check_range("scenario_params.pause", self.pause, 0.0, MAX_PAUSE))
        check_number("scenario_params.inattentive_share", self.inattentive_share, 0.0, 1.0)
        check_number("scenario_params.reaction_time", self.reaction_time, 0.0, 10.0)
        check_number("scenario_params.attention_distance", self.attention_distance, 0.0, 100.0, low_open=True)
        most = self.n_walkers + self.n_groups * self.group_size[1]
        if most > MAX_PEOPLE:
            raise ValueError(
                f"scenario_params: {self.n_walkers} walkers and {self.n_groups} groups of up to {self.group_size[1]} "
                f"are up to {most} people, more than the office holds: at most {MAX_PEOPLE} "
                f"(one per {AREA_PER_PERSON:g} m^2 of floor)"
            )


def _apart(point: np.ndarray, others: list[np.ndarray], distance: float) -> bool:
    return all(math.dist(point, q) >= distance for q in others)


def _free_point(rng: np.random.Generator, region: Region, static_map: StaticMap, clearance: float,
                taken: list[np.ndarray], separation: float, what: str) -> np.ndarray:
    """A free point of ``region`` at least ``separation`` from every ``taken`` one."""
    for _ in range(200):
        point = free_points(rng, region, static_map, clearance, 1)[0]
        if _apart(point, taken, separation):
            return point
    raise ValueError(f"no room left for {what} in region {region}: use fewer people")


def _clear_line(static_map: StaticMap, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether a person walks from ``a`` straight to ``b`` clear of walls and furniture (checked every 5 cm)."""
    steps = max(2, math.ceil(math.dist(a, b) / 0.05) + 1)
    line = np.linspace(a, b, steps)
    return bool(static_map.clearance(line).min() >= TORSO_RADIUS + 0.05)


def _near_a_door(point: np.ndarray, margin: float) -> bool:
    """Whether ``point`` stands within ``margin`` of a door's way through (inside, outside, or in it)."""
    across = abs(abs(point[1]) - CORRIDOR_WALL)       # from either corridor wall
    if across >= ROUTE_INSET + margin:
        return False
    return any(abs(point[0] - x) < DOOR_WIDTH / 2 + margin for xs in DOORS.values() for x in xs)


class OfficePeople:
    """The office floor plan among people who notice the robot: from one room, through the corridor, to another."""

    params_type = OfficePeopleParams
    env_defaults: ClassVar[dict[str, Any]] = {"time_limit": 60.0}

    def layout(self, params: OfficePeopleParams, rng: np.random.Generator, robot_radius: float,
               horizon: float) -> Layout:
        if robot_radius > largest_robot_radius():
            raise ValueError(
                f"robot.radius {robot_radius:g} m: the robot does not fit through the office's {DOOR_WIDTH:g} m doors "
                f"with {DOOR_CLEARANCE:g} m either side; robot.radius must be at most {largest_robot_radius():g} m"
            )
        static_map = office_floor_plan()
        names = list(ROOMS)
        first, second = (names[i] for i in rng.choice(len(names), size=2, replace=False))
        margin = robot_radius + GOAL_CLEARANCE
        start = free_points(rng, room_interior(first), static_map, margin, 1)[0]
        goal = free_points(rng, room_interior(second), static_map, margin, 1)[0]
        taken = [start, goal]
        routes, speeds, pauses, facing = [], [], [], []
        for _ in range(params.n_walkers):
            room_a, room_b = (names[i] for i in rng.choice(len(names), size=2, replace=False))
            route = self._walker(rng, static_map, room_a, room_b, taken)
            routes.append(route)
            speeds.append(float(rng.uniform(*params.speed)))
            pauses.append(float(rng.uniform(*params.pause)))
            facing.append(math.atan2(route[1][1] - route[0][1], route[1][0] - route[0][0]))
        for _ in range(params.n_groups):
            size = int(rng.integers(params.group_size[0], params.group_size[1] + 1))
            for member in self._group(rng, static_map, size, taken):
                routes.append(((float(member[0]), float(member[1])),))
                speeds.append(float(rng.uniform(*params.speed)))
                pauses.append(0.0)
                facing.append(float(member[2]))
        count = len(routes)
        if count == 0:
            return Layout(static_map, (float(start[0]), float(start[1]), float(rng.uniform(-math.pi, math.pi))),
                          (float(goal[0]), float(goal[1])))
        attentive = np.ones(count, dtype=bool)
        attentive[rng.permutation(count)[:round(params.inattentive_share * count)]] = False
        crowd = SocialCrowdSpec(
            starts=tuple(r[0] for r in routes), goals=tuple(r[-1] for r in routes), routes=tuple(routes),
            speeds=tuple(speeds), pauses=tuple(pauses), attentive=tuple(bool(a) for a in attentive), facing=tuple(facing),
            reaction_time=params.reaction_time, attention_distance=params.attention_distance,
            preferred_speed=max(speeds), time_horizon=2.0, time_horizon_obst=0.5, neighbor_dist=5.0,
        )
        heading = float(rng.uniform(-math.pi, math.pi))
        return Layout(static_map, (float(start[0]), float(start[1]), heading), (float(goal[0]), float(goal[1])),
                      crowd=crowd)

    @staticmethod
    def _walker(rng: np.random.Generator, static_map: StaticMap, room_a: str, room_b: str,
                taken: list[np.ndarray]) -> tuple[tuple[float, float], ...]:
        """A walker's route from a free point of ``room_a`` to one of ``room_b``, in sight of the doors it takes."""
        for _ in range(200):
            a = _free_point(rng, room_interior(room_a), static_map, TORSO_RADIUS + 0.2, taken, 1.2, "a walker")
            b = free_points(rng, room_interior(room_b), static_map, TORSO_RADIUS + 0.2, 1)[0]
            route = walker_route(room_a, a, room_b, b, rng)
            if all(_clear_line(static_map, p, q) for p, q in zip(route, route[1:])):
                taken.append(a)
                return route
        raise ValueError(f"no walker's route fits between {room_a} and {room_b}: use fewer people")

    @staticmethod
    def _group(rng: np.random.Generator, static_map: StaticMap, size: int,
               taken: list[np.ndarray]) -> list[tuple[float, float, float]]:
        """``size`` people (x, y, facing) in a ring facing its centre in a room, or in a row by the corridor wall
        facing the corridor; clear of the doors' ways."""
        regions = [*(room_interior(room) for room in ROOMS), *WALL_SPOTS]
        for _ in range(200):
            region = regions[int(rng.integers(len(regions)))]
            centre = free_points(rng, region, static_map, 0.2, 1)[0]
            if region in WALL_SPOTS:
                spots = centre + np.stack([0.6 * np.arange(size), np.zeros(size)], axis=1)
                facing = np.full(size, -math.copysign(math.pi / 2, centre[1]))
            else:
                angles = float(rng.uniform(0.0, 2 * math.pi)) + np.arange(size) * (2 * math.pi / size)
                spots = centre + GROUP_RADIUS * np.stack([np.cos(angles), np.sin(angles)], axis=1)
                facing = angles + math.pi
            clear = static_map.clearance(spots) >= TORSO_RADIUS + 0.05
            if clear.all() and all(_apart(s, taken, 1.5) and not _near_a_door(s, DOOR_BERTH) for s in spots):
                taken.extend(spots)
                wrapped = (facing + math.pi) % (2 * math.pi) - math.pi
                return [(float(x), float(y), float(f)) for (x, y), f in zip(spots, wrapped)]
        raise ValueError(f"no free spot for a group of {size}: use fewer or smaller groups")


__all__ = [
    "AREA_PER_PERSON", "CORRIDOR", "DOORS", "DOOR_WIDTH", "FLOOR_PLAN", "MAX_PEOPLE", "OfficePeople",
    "OfficePeopleParams", "ROOMS", "largest_robot_radius", "room_interior", "office_floor_plan", "walker_route",
]
