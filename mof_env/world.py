"""The pymunk world: static map, robot and moving obstacles on one sim clock with a fixed physics step.

The robot is a dynamic circle whose velocity is set every step (so contacts
push it back, as a real bumper would); obstacles are kinematic bodies moved
exactly along their behaviours; walls and polygons are static. pymunk reports
every new contact of the robot, with what it touched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pymunk

from detector.compile import COMPILED, njit
from mof_env.geometry import Pose, wrap_angle
from mof_env.maps import StaticMap
from mof_env.obstacles import DynamicShapes, Obstacles
from mof_env.records import ArrayRecord
from mof_env.robot import RobotConfig, accelerate, world_velocity

ROBOT, WALL, OBSTACLE = 1, 2, 3


@dataclass(frozen=True)
class Collision:
    """A new contact of the robot: with ``wall`` ``index`` (walls, then polygons) or ``obstacle`` ``index``."""

    time: float
    kind: Literal["wall", "obstacle"]
    index: int


@dataclass(frozen=True, eq=False)
class GroundTruth(ArrayRecord):
    """The true obstacle states at ``time``, in ``map``: centres, velocities, yaw, bounding radii and widths (m).

    For persons (``is_person``) the centre is the body's (between the hips)
    and ``feet`` holds their left and right foot, in the order of
    ``np.flatnonzero(is_person)``.
    """

    time: float
    positions: np.ndarray
    velocities: np.ndarray
    headings: np.ndarray
    radii: np.ndarray
    widths: np.ndarray
    is_box: np.ndarray
    is_person: np.ndarray
    feet: np.ndarray
    """(P, 2, 2) left and right foot (x, y) of each person."""

    def __len__(self) -> int:
        return int(self.positions.shape[0])


class World:
    """Static map, robot and obstacles in a pymunk ``Space``, advanced by :meth:`step`."""

    def __init__(
        self, static_map: StaticMap, robot: RobotConfig, robot_pose: Pose, obstacles: Obstacles, physics_dt: float
    ) -> None:
        self.static_map = static_map
        self.robot = robot
        self.obstacles = obstacles
        self.dt = physics_dt
        self.time = 0.0
        self.space = pymunk.Space()
        self._labels: dict[pymunk.Shape, tuple[Literal["wall", "obstacle"], int]] = {}
        self._add_static_map(static_map)
        self.robot_body = pymunk.Body(1.0, math.inf)
        self.robot_body.position = robot_pose[:2]
        self.robot_body.angle = robot_pose[2]
        robot_shape = pymunk.Circle(self.robot_body, robot.radius)
        robot_shape.collision_type = ROBOT
        self.space.add(self.robot_body, robot_shape)
        # Own-frame velocity: (v, w) for a unicycle, (vx, vy) for a holonomic robot.
        self.robot_velocity = np.zeros(2)
        self.pose_before: Pose = tuple(float(v) for v in robot_pose)  # type: ignore[assignment]
        self.pose: Pose = self.pose_before
        self._obstacle_bodies = self._add_obstacles(obstacles)
        self._state = obstacles.state(0.0)
        for body, p, yaw in zip(self._obstacle_bodies, self._state[0].tolist(), self._state[2].tolist()):
            body.position = p
            body.angle = yaw
        # Per obstacle body: the (vx, vy, w) last written to it.
        self._set_motion = np.zeros((obstacles.count, 3))

    def _add_static_map(self, static_map: StaticMap) -> None:
        body = self.space.static_body
        for i, (a, b) in enumerate(static_map.walls):
            shape = pymunk.Segment(body, tuple(a), tuple(b), 0.0)
            self._register(shape, WALL, ("wall", i))
        for j, polygon in enumerate(static_map.polygons):
            shape = pymunk.Poly(body, [tuple(p) for p in polygon])
            self._register(shape, WALL, ("wall", static_map.n_walls + j))

    def _add_obstacles(self, obstacles: Obstacles) -> list[pymunk.Body]:
        bodies = []
        for i in range(obstacles.count):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            if obstacles.is_box[i]:
                shape: pymunk.Shape = pymunk.Poly.create_box(body, tuple(2 * obstacles.half_sizes[i]))
            else:
                shape = pymunk.Circle(body, float(obstacles.radii[i]))
            self.space.add(body)
            self._register(shape, OBSTACLE, ("obstacle", i))
            bodies.append(body)
        return bodies

    def _register(self, shape: pymunk.Shape, collision_type: int, label: tuple[Literal["wall", "obstacle"], int]) -> None:
        shape.collision_type = collision_type
        self._labels[shape] = label
        self.space.add(shape)

    def _new_contacts(self) -> list[Collision]:
        """The robot's contacts that began in the last physics step, read from its arbiters.

        Not a pymunk collision handler: a handler holds its space, a cycle that keeps
        every episode's space (and its C memory) alive until a full garbage collection.
        """
        found: list[Collision] = []

        def visit(arbiter: pymunk.Arbiter) -> None:
            if arbiter.is_first_contact:
                a, b = arbiter.shapes
                other = b if a.collision_type == ROBOT else a
                kind, index = self._labels[other]
                found.append(Collision(self.time, kind, index))

        self.robot_body.each_arbiter(visit)
        return found

    def _place_obstacles(self, positions: np.ndarray, headings: np.ndarray, end: tuple[np.ndarray, ...]) -> None:
        """Give kinematic bodies the velocities that carry them from (``positions``, ``headings``) to ``end``."""
        # pymunk property writes cost ~1 us each, so only rows whose step velocity changed (a new leg,
        # an arc, a crowd member) are written, and re-anchored at their exact position.
        changes = step_motion_loop if COMPILED else step_motion_arrays
        changed = changes(positions, headings, end[0], end[2], self.dt, self._set_motion)
        for i in changed.tolist():
            body = self._obstacle_bodies[i]
            vx, vy, w = self._set_motion[i].tolist()
            body.position = (float(positions[i, 0]), float(positions[i, 1]))
            body.angle = float(headings[i])
            body.velocity = (vx, vy)
            body.angular_velocity = w

    # ------------------------------------------------------------------ step
    def step(self, command: np.ndarray) -> list[Collision]:
        """Advance one physics step with the robot driving toward the own-frame velocity ``command``."""
        dt, t_end = self.dt, self.time + self.dt
        self.robot_velocity = accelerate(self.robot, self.robot_velocity, command, dt)
        vx, vy, w = world_velocity(self.robot, self.robot_velocity, self.pose[2])
        body = self.robot_body
        body.velocity = (vx, vy)
        body.angular_velocity = w
        self.obstacles.step_crowd(t_end, (self.pose[0], self.pose[1]), (vx, vy))
        positions, _, headings = self._state
        end = self.obstacles.state(t_end)
        self.obstacles.step_gait(dt, *end)
        self._place_obstacles(positions, headings, end)
        self.space.step(dt)
        self.time = t_end
        self._state = end
        self.pose_before = self.pose
        x, y = body.position
        self.pose = (float(x), float(y), float(wrap_angle(body.angle)))
        return self._new_contacts()

    # --------------------------------------------------------------- queries
    def robot_pose_at(self, t: float) -> Pose:
        """The robot's map pose at ``t`` within the last physics step (linear between its ends)."""
        f = 1.0 - (self.time - t) / self.dt
        x0, y0, a0 = self.pose_before
        x1, y1, a1 = self.pose
        return (x0 + f * (x1 - x0), y0 + f * (y1 - y0), float(wrap_angle(a0 + f * wrap_angle(a1 - a0))))

    def obstacle_state(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Obstacle positions, velocities and headings now, or at ``t`` within the last physics step."""
        return self._state if t is None or t == self.time else self.obstacles.state(t)

    def shapes_at(self, t: float) -> DynamicShapes:
        """The obstacles' shapes at ``t`` within the last physics step, for the sensors."""
        positions, _, headings = self.obstacle_state(t)
        fraction = 1.0 - (self.time - t) / self.dt
        return self.obstacles.shapes(positions, headings, self.obstacles.feet_at(fraction))

    def truth(self) -> GroundTruth:
        """The obstacles' true state now."""
        positions, velocities, headings = self._state
        o = self.obstacles
        return GroundTruth(
            self.time, positions, velocities, headings, o.bounding_radii, o.widths, o.is_box, o.is_person, o.feet.copy()
        )

    @property
    def robot_world_velocity(self) -> tuple[float, float, float]:
        """(vx, vy, w) of the robot in the map frame."""
        return world_velocity(self.robot, self.robot_velocity, self.pose[2])


def step_motion_arrays(
    positions: np.ndarray, headings: np.ndarray, end_positions: np.ndarray, end_headings: np.ndarray, dt: float,
    motion: np.ndarray,
) -> np.ndarray:
    """Indices of the bodies whose step motion changed by more than 1e-9 from ``motion``; their rows updated.

    A kinematic body moving by (vx, vy, w) * ``dt`` lands exactly where its
    behaviour puts it at the step's end; ``motion`` (N, 3) holds the
    (vx, vy, w) last written to each body.
    """
    step_velocities = (end_positions - positions) / dt
    angular = wrap_angle(end_headings - headings) / dt
    linear_change = np.abs(step_velocities - motion[:, :2])
    angular_change = np.abs(angular - motion[:, 2])
    if linear_change.max(initial=0.0) <= 1e-9 and angular_change.max(initial=0.0) <= 1e-9:
        return np.zeros(0, dtype=np.intp)  # the common case: every obstacle keeps its leg
    changed = np.flatnonzero((linear_change > 1e-9).any(axis=1) | (angular_change > 1e-9))
    motion[changed, :2] = step_velocities[changed]
    motion[changed, 2] = angular[changed]
    return changed


@njit
def step_motion_loop(
    positions: np.ndarray, headings: np.ndarray, end_positions: np.ndarray, end_headings: np.ndarray, dt: float,
    motion: np.ndarray,
) -> np.ndarray:
    """:func:`step_motion_arrays` as one loop over the bodies (what numba compiles)."""
    changed = np.empty(positions.shape[0], dtype=np.intp)
    count = 0
    for i in range(positions.shape[0]):
        vx = (end_positions[i, 0] - positions[i, 0]) / dt
        vy = (end_positions[i, 1] - positions[i, 1]) / dt
        # wrap_angle's expression; numba's float % is Python's, as numpy's remainder.
        w = ((end_headings[i] - headings[i] + np.pi) % (2.0 * np.pi) - np.pi) / dt
        if abs(vx - motion[i, 0]) > 1e-9 or abs(vy - motion[i, 1]) > 1e-9 or abs(w - motion[i, 2]) > 1e-9:
            motion[i, 0], motion[i, 1], motion[i, 2] = vx, vy, w
            changed[count] = i
            count += 1
    return changed[:count]


__all__ = ["Collision", "GroundTruth", "World", "step_motion_arrays", "step_motion_loop"]
