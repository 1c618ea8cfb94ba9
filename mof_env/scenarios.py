"""Scenarios: what an episode contains (map, robot start and goal, obstacles), drawn from the episode's seed.

Each scenario has a ``Params`` dataclass (given as ``scenario_params``;
unknown keys raise an error listing the valid ones), environment defaults
it needs (``env_defaults``, overridable by the user) and a ``layout``
method. This module holds the general ones: ``navigation`` (a room or a map
file with randomly walking obstacles), ``crossing`` (lanes of traffic across
the robot's way) and ``office`` (walled rooms and a corridor). Their walkers
are persons on two legs by default (``walkers="discs"``: the 0.7 m circles
of earlier versions), their lidar is the realistic one
(``lidar={"model": "clean"}`` for the clean one) and their odometry drifts
(``OdometryConfig.realistic()``; ``odometry=OdometryConfig()`` for none). The paper's
evaluation cases are in :mod:`mof_env.paper_cases`, CrowdNav's circle
crossing in :mod:`mof_env.crowdnav`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar, Literal, Protocol, Sequence

import numpy as np

from mof_env.behaviours import MAX_PAUSE, MAX_SPEED, Conveyor, RandomWaypoints, Straight, Waypoints, check_range, free_points
from mof_env.crowd import CrowdSpec
from mof_env.geometry import Pose
from mof_env.maps import StaticMap, load_map
from mof_env.obstacles import ObstacleSpec, Shape
from mof_env.odometry import OdometryConfig
from detector.validation import check_choice, check_int, check_number, check_point

Walkers = Literal["persons", "discs"]
WALKERS = ("persons", "discs")
"""What walks in the general scenarios: persons on legs, or circles."""
REALISTIC_SENSORS: dict[str, Any] = {
    "lidar": {"model": "realistic"},
    "odometry": dataclasses.asdict(OdometryConfig.realistic()),
}
"""The environment default of the general scenarios: a lidar that fails as real ones do, and odometry
that drifts as wheel odometry does."""


def walker_shape(walkers: Walkers) -> Shape:
    """The obstacle shape of a walker."""
    return "person" if walkers == "persons" else "circle"


@dataclass(frozen=True)
class Layout:
    """One episode's contents, in the ``map`` frame."""

    static_map: StaticMap
    robot_pose: Pose
    goal: tuple[float, float]
    obstacles: tuple[ObstacleSpec, ...] = ()
    crowd: CrowdSpec | None = None
    robot_command: tuple[float, float] | None = None
    """A scripted own-frame velocity the robot follows instead of the actions (sensor-evaluation cases)."""


class Scenario(Protocol):
    params_type: ClassVar[type]
    env_defaults: ClassVar[dict[str, Any]]

    def layout(self, params: Any, rng: np.random.Generator, robot_radius: float, horizon: float) -> Layout: ...


# ------------------------------------------------------------- placement
def place_apart(
    rng: np.random.Generator, region: Sequence[float], static_map: StaticMap, clearance: float, count: int,
    separation: float, avoid: Sequence[tuple[float, float]] = (), avoid_distance: float = 0.0, tries: int = 2000,
) -> np.ndarray:
    """``count`` free points at least ``separation`` apart and ``avoid_distance`` from the ``avoid`` points."""
    placed: list[np.ndarray] = []
    avoid_points = [np.asarray(p, dtype=float) for p in avoid]
    for _ in range(tries):
        if len(placed) == count:
            return np.array(placed).reshape(-1, 2)
        p = free_points(rng, region, static_map, clearance, 1)[0]
        if all(np.hypot(*(p - q)) >= separation for q in placed) and all(
            np.hypot(*(p - q)) >= avoid_distance for q in avoid_points
        ):
            placed.append(p)
    if len(placed) == count:
        return np.array(placed).reshape(-1, 2)
    raise ValueError(
        f"cannot place {count} obstacles {separation:.2f} m apart in region {tuple(round(v, 2) for v in region)}: "
        f"only {len(placed)} fit; use fewer obstacles or a larger area"
    )


def start_and_goal(
    rng: np.random.Generator, region: Sequence[float], static_map: StaticMap, clearance: float, min_distance: float
) -> tuple[np.ndarray, np.ndarray]:
    """A free start and a free goal at least ``min_distance`` apart."""
    for _ in range(500):
        start, goal = free_points(rng, region, static_map, clearance, 2)
        if np.hypot(*(goal - start)) >= min_distance:
            return start, goal
    raise ValueError(f"no start and goal {min_distance} m apart fit in region {tuple(region)}")


def check_inside(name: str, point: Sequence[float], static_map: StaticMap) -> None:
    """Raise unless ``point`` lies within the bounds of the map's geometry."""
    xmin, ymin, xmax, ymax = static_map.bounds
    x, y = point
    if not (xmin <= x <= xmax and ymin <= y <= ymax):
        raise ValueError(
            f"{name} {(float(x), float(y))} lies outside the map {static_map.name!r}, "
            f"x in [{xmin:g}, {xmax:g}] and y in [{ymin:g}, {ymax:g}]"
        )


def check_free(name: str, point: Sequence[float], static_map: StaticMap, clearance: float) -> None:
    """Raise unless ``point`` lies in the map, at least ``clearance`` from every wall and outside every polygon."""
    check_inside(name, point, static_map)
    gap = float(static_map.clearance(np.array([point], dtype=float))[0])
    if gap < clearance:
        raise ValueError(f"{name} {tuple(point)} is inside or within {clearance} m of a wall (clearance {gap:.3f} m)")


def _random_obstacles(
    rng: np.random.Generator, region: Sequence[float], starts: np.ndarray,
    speed: tuple[float, float], box_fraction: float, pause: tuple[float, float], walkers: Walkers,
) -> tuple[ObstacleSpec, ...]:
    """Walkers and boxes moving between random waypoints of ``region`` from ``starts``."""
    specs = []
    for p in starts:
        shape = "box" if rng.random() < box_fraction else walker_shape(walkers)
        behaviour = RandomWaypoints(tuple(region), speed=speed, pause=pause, start=(float(p[0]), float(p[1])))
        specs.append(ObstacleSpec(behaviour, shape=shape))
    return tuple(specs)


# ------------------------------------------------------------ navigation
@dataclass(frozen=True)
class NavigationParams:
    """A room (or a map file) with obstacles walking between random waypoints."""

    width: float = 10.0
    height: float = 10.0
    map_file: str | None = None
    """A map file (documented JSON/YAML, or ROS map_server YAML) instead of the room."""
    n_obstacles: int = 10
    speed: tuple[float, float] = (0.3, 1.5)
    """(min, max) speed (m/s, in (0, 10]) drawn per leg; a single number is a fixed speed."""
    pause: tuple[float, float] = (0.0, 1.0)
    """(min, max) pause (s, in [0, 3600]) at each waypoint; a single number is a fixed pause."""
    box_fraction: float = 0.5
    min_goal_distance: float = 4.0
    start: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    walkers: Walkers = "persons"

    def __post_init__(self) -> None:
        check_choice("scenario_params.walkers", self.walkers, WALKERS)
        check_number("scenario_params.width", self.width, 2.0, 1000.0)
        check_number("scenario_params.height", self.height, 2.0, 1000.0)
        check_int("scenario_params.n_obstacles", self.n_obstacles, 0, 500)
        check_number("scenario_params.box_fraction", self.box_fraction, 0.0, 1.0)
        check_number("scenario_params.min_goal_distance", self.min_goal_distance, 0.0, 1000.0)
        object.__setattr__(self, "speed", check_range("scenario_params.speed", self.speed, 0.0, MAX_SPEED, low_open=True))
        object.__setattr__(self, "pause", check_range("scenario_params.pause", self.pause, 0.0, MAX_PAUSE))
        static_map = self.static_map  # a map file is read here, once, and its errors show at gym.make
        for name in ("start", "goal"):
            if getattr(self, name) is not None:
                check_point(f"scenario_params.{name}", getattr(self, name))
                check_inside(f"scenario_params.{name}", getattr(self, name), static_map)

    @cached_property
    def static_map(self) -> StaticMap:
        """The room, or the map file (read once, at construction)."""
        if self.map_file is not None:
            return load_map(self.map_file)
        return StaticMap.rectangle(-self.width / 2, -self.height / 2, self.width / 2, self.height / 2)


class Navigation:
    """General navigation among moving obstacles."""

    params_type = NavigationParams
    env_defaults: ClassVar[dict[str, Any]] = REALISTIC_SENSORS

    def layout(self, params: NavigationParams, rng: np.random.Generator, robot_radius: float, horizon: float) -> Layout:
        static_map = params.static_map
        region = static_map.bounds
        margin = robot_radius + 0.1
        if params.start is None or params.goal is None:
            start, goal = start_and_goal(rng, region, static_map, margin, params.min_goal_distance)
        start = np.array(params.start, dtype=float) if params.start is not None else start
        goal = np.array(params.goal, dtype=float) if params.goal is not None else goal
        check_free("start", start, static_map, robot_radius)
        check_free("goal", goal, static_map, robot_radius)
        obstacle_starts = place_apart(
            rng, region, static_map, 0.5, params.n_obstacles, separation=0.9,
            avoid=[tuple(start)], avoid_distance=robot_radius + 1.5,
        )
        obstacles = _random_obstacles(
            rng, region, obstacle_starts, params.speed, params.box_fraction, params.pause, params.walkers
        )
        heading = float(rng.uniform(-math.pi, math.pi))
        return Layout(static_map, (float(start[0]), float(start[1]), heading), (float(goal[0]), float(goal[1])), obstacles)


# -------------------------------------------------------------- crossing
@dataclass(frozen=True)
class CrossingParams:
    """Lanes of traffic along x (alternating directions) between the robot's start (south) and goal (north)."""

    n_lanes: int = 3
    lane_spacing: float = 1.6
    per_lane: int = 2
    speed: tuple[float, float] = (0.5, 1.5)
    """(min, max) speed (m/s, in (0, 10]) drawn per lane; a single number is a fixed speed."""
    length: float = 14.0
    """Length of the lanes and width of the area (m)."""
    box_fraction: float = 0.5
    walkers: Walkers = "persons"

    def __post_init__(self) -> None:
        check_choice("scenario_params.walkers", self.walkers, WALKERS)
        check_int("scenario_params.n_lanes", self.n_lanes, 1, 50)
        check_number("scenario_params.lane_spacing", self.lane_spacing, 0.8, 100.0)
        check_int("scenario_params.per_lane", self.per_lane, 0, 50)
        check_number("scenario_params.length", self.length, 4.0, 1000.0)
        check_number("scenario_params.box_fraction", self.box_fraction, 0.0, 1.0)
        object.__setattr__(self, "speed", check_range("scenario_params.speed", self.speed, 0.0, MAX_SPEED, low_open=True))


class Crossing:
    """Crossing traffic: the robot goes north across lanes of obstacles moving east or west."""

    params_type = CrossingParams
    env_defaults: ClassVar[dict[str, Any]] = REALISTIC_SENSORS

    def layout(self, params: CrossingParams, rng: np.random.Generator, robot_radius: float, horizon: float) -> Layout:
        half_lanes = (params.n_lanes - 1) * params.lane_spacing / 2
        half_y = half_lanes + 3.0
        half_x = params.length / 2
        static_map = StaticMap.rectangle(-half_x, -half_y, half_x, half_y, name="crossing")
        specs = []
        for lane in range(params.n_lanes):
            y = -half_lanes + lane * params.lane_spacing
            direction = 1.0 if lane % 2 == 0 else -1.0
            ends = ((-half_x + 0.5) * direction, (half_x - 0.5) * direction)
            speed = float(rng.uniform(*params.speed))
            offset = rng.random()
            for k in range(params.per_lane):
                shape = "box" if rng.random() < params.box_fraction else walker_shape(params.walkers)
                behaviour = Conveyor((ends[0], y), (ends[1], y), speed, phase=(offset + k / params.per_lane) % 1.0)
                specs.append(ObstacleSpec(behaviour, shape=shape))
        start = (float(rng.uniform(-1.0, 1.0)), -half_y + 1.0, math.pi / 2)
        goal = (float(rng.uniform(-1.0, 1.0)), half_y - 1.0)
        return Layout(static_map, start, goal, tuple(specs))


# ---------------------------------------------------------------- office
def office_map() -> StaticMap:
    """A 20 m x 12 m floor: a corridor along y = 0 (2 m wide), three rooms north, two south, doors 1.2 m wide."""
    walls: list[tuple[tuple[float, float], tuple[float, float]]] = []

    def wall_with_doors(y: float, doors: Sequence[float]) -> None:
        x = -10.0
        for centre in doors:
            walls.append(((x, y), (centre - 0.6, y)))
            x = centre + 0.6
        walls.append(((x, y), (10.0, y)))

    walls += [((-10, -6), (10, -6)), ((10, -6), (10, 6)), ((10, 6), (-10, 6)), ((-10, 6), (-10, -6))]
    wall_with_doors(1.0, (-6.5, 0.5, 7.0))
    wall_with_doors(-1.0, (-4.0, 5.0))
    walls += [((-3.0, 1.0), (-3.0, 6.0)), ((4.0, 1.0), (4.0, 6.0)), ((1.0, -1.0), (1.0, -6.0))]
    tables = (
        [(-8.0, 3.0), (-6.5, 3.0), (-6.5, 4.0), (-8.0, 4.0)],
        [(0.0, 3.5), (1.5, 3.5), (1.5, 4.5), (0.0, 4.5)],
        [(-5.5, -4.5), (-3.5, -4.5), (-3.5, -3.5), (-5.5, -3.5)],
        [(6.0, -4.0), (7.0, -4.0), (7.0, -3.0), (6.0, -3.0)],
    )
    return StaticMap(np.array(walls, dtype=float), tuple(np.array(t) for t in tables), name="office")


OFFICE_ROOMS = (
    (-9.6, 1.4, -3.4, 5.6), (-2.6, 1.4, 3.6, 5.6), (4.4, 1.4, 9.6, 5.6),
    (-9.6, -5.6, 0.6, -1.4), (1.4, -5.6, 9.6, -1.4),
)
"""Rooms of :func:`office_map` as (xmin, ymin, xmax, ymax)."""


@dataclass(frozen=True)
class OfficeParams:
    """Obstacles patrolling the corridor, walking in the rooms, and standing until they set off."""

    n_corridor: int = 3
    n_rooms: int = 3
    n_waiting: int = 1
    speed: tuple[float, float] = (0.4, 1.2)
    """(min, max) speed (m/s, in (0, 10]) drawn per obstacle; a single number is a fixed speed."""
    walkers: Walkers = "persons"

    def __post_init__(self) -> None:
        check_choice("scenario_params.walkers", self.walkers, WALKERS)
        for name in ("n_corridor", "n_rooms", "n_waiting"):
            check_int(f"scenario_params.{name}", getattr(self, name), 0, 50)
        object.__setattr__(self, "speed", check_range("scenario_params.speed", self.speed, 0.0, MAX_SPEED, low_open=True))


class Office:
    """A walled office: from one room, through the corridor, to another room."""

    params_type = OfficeParams
    env_defaults: ClassVar[dict[str, Any]] = {"time_limit": 60.0, **REALISTIC_SENSORS}

    def layout(self, params: OfficeParams, rng: np.random.Generator, robot_radius: float, horizon: float) -> Layout:
        static_map = office_map()
        first, second = rng.choice(len(OFFICE_ROOMS), size=2, replace=False)
        margin = robot_radius + 0.2
        start = free_points(rng, OFFICE_ROOMS[first], static_map, margin, 1)[0]
        goal = free_points(rng, OFFICE_ROOMS[second], static_map, margin, 1)[0]
        specs: list[ObstacleSpec] = []
        walker = walker_shape(params.walkers)
        for _ in range(params.n_corridor):
            y = float(rng.uniform(-0.45, 0.45))
            x0, x1 = sorted(rng.uniform(-9.3, 9.3, 2))
            if x1 - x0 < 2.0:
                x0, x1 = -9.0, 9.0
            points = ((float(x0), y), (float(x1), y))
            if rng.random() < 0.5:
                points = points[::-1]
            behaviour = Waypoints(points, float(rng.uniform(*params.speed)), pause=0.5, mode="pingpong")
            specs.append(ObstacleSpec(behaviour, shape=walker))
        for _ in range(params.n_rooms):
            room = OFFICE_ROOMS[int(rng.integers(len(OFFICE_ROOMS)))]
            p = place_apart(rng, room, static_map, 0.55, 1, 0.0, avoid=[tuple(start)], avoid_distance=1.5)[0]
            behaviour = RandomWaypoints(room, speed=params.speed, pause=(0.0, 2.0), start=(float(p[0]), float(p[1])))
            specs.append(ObstacleSpec(behaviour, shape="box" if rng.random() < 0.5 else walker))
        for _ in range(params.n_waiting):
            x = float(rng.uniform(-8.0, 8.0))
            direction = 1.0 if x < 0 else -1.0
            speed = float(rng.uniform(*params.speed))
            # Stands in the corridor, then walks 6 m along it and stops again.
            start_time = float(rng.uniform(2.0, 10.0))
            behaviour = Straight((x, -0.3), (direction * speed, 0.0), start_time, start_time + 6.0 / speed)
            specs.append(ObstacleSpec(behaviour, shape=walker))
        heading = float(rng.uniform(-math.pi, math.pi))
        return Layout(static_map, (float(start[0]), float(start[1]), heading), (float(goal[0]), float(goal[1])), tuple(specs))


__all__ = [
    "Crossing",
    "CrossingParams",
    "Layout",
    "Navigation",
    "NavigationParams",
    "OFFICE_ROOMS",
    "Office",
    "OfficeParams",
    "REALISTIC_SENSORS",
    "Scenario",
    "WALKERS",
    "Walkers",
    "check_free",
    "check_inside",
    "office_map",
    "place_apart",
    "start_and_goal",
    "walker_shape",
]
