"""The flow-field planner: global path, combined field and controller behind one object."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from flowfield.config import FlowFieldConfig
from flowfield.controllers import Controller, HolonomicCommand, UnicycleCommand, UnicycleController
from flowfield.fields import (
    FieldTerms, PairGeometry, attraction, dipole_raw, keep_progress, meeting_weights, nearest_points, object_clearance,
    object_core, object_radii, repulsion_from, shape_dipole, tangential,
)
from flowfield.global_path import GlobalPath, GridRouter, NoPathError, PathQuery, format_numbers
from flowfield.governor import (
    Candidates, Obstacles, Paths, choose, first_contact, holonomic_candidates, holonomic_paths, sample_times, unicycle_candidates,
    unicycle_paths,
)
from flowfield.static_map import FloatArray, StaticMap

_GRID_BLOCK = 2048
"""Points per block when evaluating the field on a grid."""

REACH = 1e6
"""Objects and lidar returns farther than this (m, along x or y) from every query point have no effect.

Far beyond any term's influence; dropping them keeps squared distances far from overflowing.
"""


class FlowFieldPlanner:
    """Dipole flow-field navigation on a static map among moving objects (all inputs in ``map``).

    ``set_goal`` plans the global path; ``command`` returns the velocity
    command of one control step and plans again when the robot strayed
    farther than ``config.replan_distance`` from the path.
    """

    def __init__(self, static_map: StaticMap, robot_radius: float,
                 config: FlowFieldConfig | None = None, controller: Controller | None = None):
        if not isinstance(static_map, StaticMap):
            raise TypeError(f"static_map must be a StaticMap, got {type(static_map).__name__}")
        if not (isinstance(robot_radius, (int, float)) and math.isfinite(robot_radius) and robot_radius > 0):
            raise ValueError(f"robot_radius must be a positive number of metres, got {robot_radius!r}")
        self.robot_radius = float(robot_radius)
        self.config = config or FlowFieldConfig()
        if not isinstance(self.config, FlowFieldConfig):
            raise TypeError(f"config must be a FlowFieldConfig, got {type(self.config).__name__}")
        self.controller: Controller = controller or UnicycleController()
        self.replans = 0
        """Number of plans made after the first one for the current goal."""
        self._set_router(static_map)
        self._path: GlobalPath | None = None
        self._goal: FloatArray | None = None
        self._last_position: FloatArray | None = None
        self._governed: tuple[float, float] | None = None
        """The governor's last replacement for the field's command (None: it kept the field's)."""
        self._times = sample_times(self.config.governor_horizon, self.config.governor_step)

    # ------------------------------------------------------------------ plans
    @property
    def map(self) -> StaticMap:
        return self._router.map

    @property
    def path(self) -> GlobalPath:
        if self._path is None:
            raise RuntimeError("no goal set: call set_goal(start_xy, goal_xy) first")
        return self._path

    @property
    def goal(self) -> FloatArray:
        return self.path.goal

    def set_goal(self, start_xy: Sequence[float], goal_xy: Sequence[float]) -> GlobalPath:
        """Plan the global path from ``start_xy`` to ``goal_xy`` (m); raises NoPathError if there is none."""
        start, goal = _as_point("start_xy", start_xy), _as_point("goal_xy", goal_xy)
        self._path, self._goal = None, None  # a failed plan leaves no stale goal behind
        self._router.set_goal(goal)
        self._path = self._router.path_from(start, self.config.path_lookahead)
        self._goal = goal
        self._last_position = start
        self._governed = None
        self.replans = 0
        return self._path

    def set_map(self, static_map: StaticMap) -> None:
        """Replace the static map; with a goal set, plan again from the last known position."""
        if not isinstance(static_map, StaticMap):
            raise TypeError(f"static_map must be a StaticMap, got {type(static_map).__name__}")
        self._set_router(static_map)
        if self._goal is not None and self._last_position is not None:
            self._router.set_goal(self._goal)
            self._replan(self._last_position)

    # ---------------------------------------------------------------- control
    def command(self, pose_xyyaw: Sequence[float], robot_velocity_xy: Sequence[float],
                obj_positions: np.ndarray | None = None, obj_velocities: np.ndarray | None = None,
                lidar_points: np.ndarray | None = None,
                obj_radii: np.ndarray | None = None) -> UnicycleCommand | HolonomicCommand:
        """The command for one step: ``(v, w)`` for a unicycle, ``(vx, vy)`` in ``map`` for a holonomic robot.

        ``pose_xyyaw`` (m, m, rad) and ``robot_velocity_xy`` (m/s) are the robot's;
        objects are ``(K, 2)`` positions and velocities and ``(K,)`` radii (default
        ``config.object_radius``), lidar returns ``(N, 2)`` points. Raises ``NoPathError``
        when the robot is outside the map and has to plan again (or is over ``REACH`` from it).
        """
        x, y, yaw = _as_floats("pose_xyyaw", pose_xyyaw, 3)
        position = np.array([x, y])
        velocity = _as_point("robot_velocity_xy", robot_velocity_xy)
        x0, y0, x1, y1 = self.map.bounds
        if not (x0 - REACH <= x <= x1 + REACH and y0 - REACH <= y <= y1 + REACH):
            raise self._outside_map(position)
        query = self.path.query(position[None])
        if query.distance[0] > self.config.replan_distance:
            self._replan(position)
            query = self.path.query(position[None])
        self._last_position = position
        positions, velocities = _as_objects(obj_positions, obj_velocities)
        radii = _as_radii(obj_radii, len(positions))
        near = _within_reach(position[None], positions)
        positions, velocities, radii = positions[near], velocities[near], None if radii is None else radii[near]
        lidar = self._usable_lidar(lidar_points, position[None])
        owners = self._lidar_owners(lidar, positions, radii)
        # returns on a perceived object are avoided through the object, with its motion
        terms = self._terms(position[None], velocity[None], positions, velocities, lidar[owners < 0], query, radii)
        field = terms.total[0].tolist()
        gx, gy = self.path.goal.tolist()
        command = self.controller.command(field, terms.attraction[0].tolist(), yaw, float(terms.clearance[0]),
                                          math.hypot(gx - x, gy - y))
        if self.config.governor_horizon > 0.0 and (len(positions) or len(lidar)):
            obstacles = self._obstacles(position, positions, velocities, radii, lidar, owners)
            if len(obstacles.positions):
                reference = command
                if self.config.governor_reference == "base":
                    base = terms.attraction[0].tolist()
                    reference = self.controller.command(base, base, yaw, float(terms.clearance[0]),
                                                        math.hypot(gx - x, gy - y))
                command = self._govern(command, reference, (x, y, yaw), velocity, obstacles)
        return command

    def _obstacles(self, position: FloatArray, positions: FloatArray, velocities: FloatArray,
                   radii: FloatArray | None, lidar: FloatArray, owners: np.ndarray) -> Obstacles:
        """What the governor avoids: the objects, and the nearest lidar returns as points (radius 0).

        A return on a perceived object moves with it (its surface shape, which the
        object's radius only approximates); any other return stands still.
        """
        cfg = self.config
        radii = np.full(len(positions), cfg.object_radius) if radii is None else radii
        # only objects that can come within reach during the horizon matter
        travel = (np.hypot(velocities[:, 0], velocities[:, 1]) + self.controller.config.v_max) * cfg.governor_horizon
        gap = np.hypot(positions[:, 0] - position[0], positions[:, 1] - position[1]) - radii - self.robot_radius
        near = gap < travel + cfg.governor_margin
        # owner -1 picks the appended zero row: a standing return
        owner_velocities = np.concatenate([velocities, np.zeros((1, 2))])
        positions, velocities, radii = positions[near], velocities[near], radii[near]
        k = min(cfg.governor_lidar_points, len(lidar))
        if k:
            gap = np.hypot(lidar[:, 0] - position[0], lidar[:, 1] - position[1])
            nearest = np.argpartition(gap, k - 1)[:k]
            moving = owner_velocities[owners[nearest]]
            positions = np.concatenate([positions, lidar[nearest]])
            velocities = np.concatenate([velocities, moving])
            radii = np.concatenate([radii, np.zeros(k)])
        return Obstacles(positions, velocities, radii, self.map, self.robot_radius)

    def _govern(self, command: UnicycleCommand | HolonomicCommand, reference: tuple[float, float],
                pose: tuple[float, float, float], velocity: FloatArray,
                obstacles: Obstacles) -> UnicycleCommand | HolonomicCommand:
        """The governor's choice between ``command`` and its alternatives, ranked by closeness to ``reference``
        (see :mod:`flowfield.governor`)."""
        cfg, limits = self.config, self.controller.config
        times = self._times
        x, y, yaw = pose
        origin = np.array([x, y])
        field = Candidates(np.array([command], dtype=float), np.full(1, math.inf))
        # most steps the field's own command is clear: check it alone before the alternatives
        if math.isinf(first_contact(origin, self._paths_of(field, x, y, yaw, velocity, times), times, obstacles,
                                    cfg.governor_margin)[0]):
            self._governed = None
            return command
        unicycle = isinstance(command, UnicycleCommand)
        if unicycle:
            candidates = unicycle_candidates(command, limits.v_max, limits.w_max, limits.reverse_speed)
            scale = np.array([limits.v_max, limits.w_max])
        else:
            candidates = holonomic_candidates(command, limits.v_max, cfg.governor_headings)
            scale = np.array([limits.v_max, limits.v_max])
        paths = self._paths_of(candidates, x, y, yaw, velocity, times)
        contact = first_contact(origin, paths, times, obstacles, cfg.governor_margin)
        index = choose(candidates.commands, contact, scale, self._governed, reference)
        chosen = candidates.commands[index].tolist()
        self._governed = None if index == 0 else (chosen[0], chosen[1])
        return UnicycleCommand(*chosen) if unicycle else HolonomicCommand(*chosen)

    def _paths_of(self, candidates: Candidates, x: float, y: float, yaw: float, velocity: FloatArray,
                  times: FloatArray) -> Paths:
        """The governor's rollouts of ``candidates`` for this planner's controller."""
        acceleration = self.controller.config.max_acceleration
        if isinstance(self.controller, UnicycleController):
            speed = float(velocity[0] * math.cos(yaw) + velocity[1] * math.sin(yaw))
            return unicycle_paths(x, y, yaw, speed, candidates.commands, times, acceleration, candidates.holds)
        return holonomic_paths(x, y, velocity, candidates.commands, times, acceleration)

    def reached(self, position_xy: Sequence[float]) -> bool:
        """Whether ``position_xy`` is within the controller's goal tolerance."""
        p = _as_point("position_xy", position_xy)
        return math.hypot(*(self.goal - p)) <= self.controller.config.goal_tolerance

    # ----------------------------------------------------------------- fields
    def field_at(self, points: np.ndarray, robot_velocities: np.ndarray,
                 obj_positions: np.ndarray | None = None, obj_velocities: np.ndarray | None = None,
                 lidar_points: np.ndarray | None = None) -> FieldTerms:
        """Every term of the field felt by a robot at each point ``(N, 2)`` moving with ``(N, 2)`` velocities.

        With ``config.robot_moment == "intent"`` the velocities are not used for the dipoles.
        """
        points = _as_points("points", points)
        moments = _as_points("robot_velocities", robot_velocities)
        if moments.shape != points.shape:
            raise ValueError(f"robot_velocities must match points {points.shape}, got {moments.shape}")
        positions, velocities = _as_objects(obj_positions, obj_velocities)
        near = _within_reach(points, positions)
        positions, velocities = positions[near], velocities[near]
        lidar = self._usable_lidar(lidar_points, points)
        lidar = lidar[self._lidar_owners(lidar, positions, None) < 0]
        return self._terms(points, moments, positions, velocities, lidar)

    def field_on_grid(self, xs: np.ndarray, ys: np.ndarray,
                      obj_positions: np.ndarray | None = None, obj_velocities: np.ndarray | None = None,
                      lidar_points: np.ndarray | None = None,
                      robot_velocity_xy: Sequence[float] | None = None) -> tuple[FloatArray, FloatArray]:
        """The total field on the grid ``xs`` x ``ys`` (1-D, m) as ``(fx, fy)``, each ``(len(ys), len(xs))``.

        The robot's dipole moment at each grid point is ``robot_velocity_xy``
        when given (and ``config.robot_moment`` is ``velocity``), else the
        velocity of a robot following the base field at the controller's
        ``v_max`` (the field such a robot would feel there).
        """
        xs = np.asarray(xs, dtype=float)
        ys = np.asarray(ys, dtype=float)
        if xs.ndim != 1 or ys.ndim != 1 or not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
            raise ValueError("xs and ys must be finite 1-D arrays of coordinates (m)")
        gx, gy = np.meshgrid(xs, ys)
        points = np.stack([gx.ravel(), gy.ravel()], axis=1)
        positions, velocities = _as_objects(obj_positions, obj_velocities)
        near = _within_reach(points, positions)
        positions, velocities = positions[near], velocities[near]
        lidar = self._usable_lidar(lidar_points, points)
        lidar = lidar[self._lidar_owners(lidar, positions, None) < 0]
        if robot_velocity_xy is None:
            moments = None
        else:
            moments = np.broadcast_to(_as_point("robot_velocity_xy", robot_velocity_xy), points.shape)
        total = np.empty_like(points)
        # blocks of points keep the (points x objects) temporaries in cache: ~2x faster than one pass
        for begin in range(0, len(points), _GRID_BLOCK):
            block = slice(begin, begin + _GRID_BLOCK)
            block_moments = None if moments is None else moments[block]
            total[block] = self._terms(points[block], block_moments, positions, velocities, lidar).total
        return total[:, 0].reshape(gx.shape), total[:, 1].reshape(gx.shape)

    # -------------------------------------------------------------- internals
    def _terms(self, points: FloatArray, moments: FloatArray | None, positions: FloatArray,
               velocities: FloatArray, lidar: FloatArray, query: PathQuery | None = None,
               radii: FloatArray | None = None) -> FieldTerms:
        cfg = self.config
        path = self.path
        query = path.query(points) if query is None else query
        att = attraction(points, query, path.goal)
        norm = np.maximum(np.hypot(att[:, 0], att[:, 1]), 1e-12)
        intent = att * (self.controller.config.v_max / norm)[:, None]
        if moments is None or cfg.robot_moment == "intent":
            moments = intent

        zeros = np.zeros_like(points)
        map_rep, lidar_rep, dipole, core, pairs = zeros, zeros, zeros, zeros, None
        centres, map_distance = self.map.nearest_obstacle(points)
        clearance = map_distance - self.robot_radius
        if (clearance < cfg.static_influence).any():  # else the map is out of reach everywhere
            map_rep, _ = repulsion_from(points, centres, map_distance, self.robot_radius, cfg)
            if cfg.progress_preserving_repulsion:
                map_rep = keep_progress(map_rep, query, cfg)
        if len(lidar):
            sources, lidar_distance = nearest_points(points, lidar)
            lidar_rep, lidar_clearance = repulsion_from(points, sources, lidar_distance, self.robot_radius, cfg)
            clearance = np.minimum(clearance, lidar_clearance)
        if len(positions):
            pairs = PairGeometry.of(points, positions)
            weights = None
            if cfg.ttc_horizon > 0.0:
                weights = meeting_weights(pairs, intent, velocities, self.robot_radius, cfg, radii)
            dipole = shape_dipole(dipole_raw(points, moments, positions, velocities, cfg, pairs, weights), cfg)
            if cfg.object_core:
                core = object_core(points, positions, velocities, self.robot_radius, cfg, pairs, radii, weights,
                                   intent if cfg.relative_core else None)
            clearance = np.minimum(clearance, object_clearance(pairs, self.robot_radius, cfg, radii, weights))
        if cfg.goal_fade_distance > 0.0 and (len(positions) or len(lidar)):
            # the goal stays reachable next to a standing person: the governor, not the field, keeps it safe there
            goal = path.goal
            near_goal = np.hypot(goal[0] - points[:, 0], goal[1] - points[:, 1]) / cfg.goal_fade_distance
            fade = np.minimum(near_goal, 1.0) ** 2
            dipole, core, lidar_rep = dipole * fade[:, None], core * fade[:, None], lidar_rep * fade[:, None]
        tangent = tangential(points, att, dipole + core + lidar_rep, moments, positions, velocities, cfg, pairs)
        return FieldTerms(att, map_rep, lidar_rep, dipole, core, tangent, clearance)

    def _usable_lidar(self, lidar_points: np.ndarray | None, points: FloatArray) -> FloatArray:
        """Validated lidar returns ``(N, 2)`` within reach of ``points``; with progress-preserving repulsion,
        less those the map explains."""
        if lidar_points is None:
            return np.zeros((0, 2))
        lidar = _as_points("lidar_points", lidar_points)
        lidar = lidar[_within_reach(points, lidar)]
        if len(lidar) and self.config.progress_preserving_repulsion:
            # returns of mapped obstacles are already repelled by the map
            _, mapped_gap = self.map.nearest_obstacle(lidar)
            lidar = lidar[mapped_gap > self.config.lidar_map_tolerance]
        return lidar

    def _lidar_owners(self, lidar: FloatArray, positions: FloatArray, radii: FloatArray | None) -> np.ndarray:
        """Index of the object each return lies on (within ``lidar_object_tolerance`` of its edge), else -1."""
        tolerance = self.config.lidar_object_tolerance
        if not (len(lidar) and len(positions)) or tolerance == 0.0:
            return np.full(len(lidar), -1)
        dx = lidar[:, None, 0] - positions[None, :, 0]
        dy = lidar[:, None, 1] - positions[None, :, 1]
        excess = np.sqrt(dx * dx + dy * dy) - object_radii(radii, self.config) - tolerance
        nearest = np.argmin(excess, axis=1)
        return np.where(excess[np.arange(len(lidar)), nearest] <= 0.0, nearest, -1)

    def _set_router(self, static_map: StaticMap) -> None:
        self._router = GridRouter(static_map, self.robot_radius, self.config.path_margin)

    def _outside_map(self, position: FloatArray) -> NoPathError:
        return NoPathError(f"the robot at {format_numbers(position)} is outside the map bounds "
                           f"{format_numbers(self.map.bounds)}: there is no path to plan from there")

    def _replan(self, position: FloatArray) -> None:
        if not self.map.cells_of(position[None])[2][0]:
            raise self._outside_map(position)
        self._path = self._router.path_from(position, self.config.path_lookahead, snap_start=True)
        self.replans += 1


def _within_reach(points: FloatArray, targets: FloatArray) -> np.ndarray:
    """Whether each target ``(K, 2)`` lies within :data:`REACH` of the bounding box of ``points`` ``(N, 2)``."""
    low, high = points.min(axis=0) - REACH, points.max(axis=0) + REACH
    return ((targets >= low) & (targets <= high)).all(axis=1)


def _as_floats(name: str, value: Sequence[float], count: int) -> list[float]:
    # plain floats: checking a 2- or 3-vector through numpy costs several microseconds per call
    try:
        numbers = [float(v) for v in value]
    except (TypeError, ValueError):
        numbers = []
    if len(numbers) != count or not all(math.isfinite(v) for v in numbers):
        raise ValueError(f"{name} must be {count} finite numbers, got {value!r}")
    return numbers


def _as_point(name: str, value: Sequence[float]) -> FloatArray:
    return np.array(_as_floats(name, value, 2))


def _as_points(name: str, value: np.ndarray) -> FloatArray:
    p = np.asarray(value, dtype=float)
    if p.size == 0:
        return np.zeros((0, 2))
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{name} contains non-finite values")
    return p


def _as_radii(radii: np.ndarray | None, count: int) -> FloatArray | None:
    if radii is None:
        return None
    r = np.asarray(radii, dtype=float).reshape(-1)
    if r.shape != (count,) or not (np.isfinite(r).all() and (r > 0).all()):
        raise ValueError(f"obj_radii must be {count} positive finite radii (m), one per object, got {radii!r}")
    return r


def _as_objects(positions: np.ndarray | None, velocities: np.ndarray | None) -> tuple[FloatArray, FloatArray]:
    if positions is None and velocities is None:
        return np.zeros((0, 2)), np.zeros((0, 2))
    if positions is None or velocities is None:
        raise ValueError("obj_positions and obj_velocities must be given together")
    p = _as_points("obj_positions", positions)
    v = _as_points("obj_velocities", velocities)
    if p.shape != v.shape:
        raise ValueError(f"obj_positions {p.shape} and obj_velocities {v.shape} must have the same shape")
    return p, v
