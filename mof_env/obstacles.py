"""Moving obstacles: their shapes and the state of all of them at any instant.

Three kinds: circles (discs), boxes, and persons. A person's body (a torso
circle) moves as a disc would, through the same behaviours, Timeline and
crowd, and is what collisions and the depth camera meet; its two legs, moved
by :class:`mof_env.gait.Gait` every physics step, are what a lidar mounted
below ``leg_height`` sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal, Sequence

import numpy as np

from mof_env.behaviours import Behaviour, Timeline
from mof_env.crowd import CrowdSpec
from mof_env.gait import Gait, GaitConfig
from mof_env.geometry import box_corners
from mof_env.maps import StaticMap
from detector.validation import check_choice, check_number

Shape = Literal["circle", "box", "person"]
SHAPES: tuple[str, ...] = ("circle", "box", "person")

PAPER_OBJECT_WIDTH = 0.7
"""Width of the paper's test object (m)."""
TORSO_RADIUS = 0.25
"""A person's body radius (m): what collisions and the depth camera meet."""
LEG_HEIGHT = 0.75
"""A lidar mounted below this height (m) sees a person's legs; above it, the torso."""


@dataclass(frozen=True)
class ObstacleSpec:
    """One scripted obstacle: a circle (``radius``), a box (``length`` along its heading x ``width``) or a person.

    A person's ``radius`` is its torso's (default :data:`TORSO_RADIUS`; a
    circle's default is half the paper's 0.7 m object); its legs step as
    ``gait`` says and reach up to ``leg_height``.
    """

    behaviour: Behaviour
    shape: Shape = "circle"
    radius: float | None = None
    length: float = 0.4
    width: float = PAPER_OBJECT_WIDTH
    height: float = 1.7
    gait: GaitConfig = GaitConfig()
    leg_height: float = LEG_HEIGHT

    def __post_init__(self) -> None:
        check_choice("obstacle.shape", self.shape, SHAPES)
        if self.radius is None:
            object.__setattr__(self, "radius", TORSO_RADIUS if self.shape == "person" else PAPER_OBJECT_WIDTH / 2)
        check_number("obstacle.radius", self.radius, 0.0, 10.0, low_open=True)
        check_number("obstacle.length", self.length, 0.0, 20.0, low_open=True)
        check_number("obstacle.width", self.width, 0.0, 20.0, low_open=True)
        check_number("obstacle.height", self.height, 0.0, 20.0, low_open=True)
        check_number("obstacle.leg_height", self.leg_height, 0.0, self.height, low_open=True)
        if not isinstance(self.gait, GaitConfig):
            raise TypeError(f"obstacle.gait must be a GaitConfig, got {self.gait!r}")
        if not callable(getattr(self.behaviour, "legs", None)):
            raise TypeError(f"obstacle.behaviour must be a behaviour (Straight, Arc, ...), got {self.behaviour!r}")

    @property
    def bounding_radius(self) -> float:
        assert self.radius is not None
        return 0.5 * math.hypot(self.length, self.width) if self.shape == "box" else self.radius


@dataclass(frozen=True)
class PersonCrowdSpec(CrowdSpec):
    """A crowd of persons: ``radius`` is each torso's, legs stepping as ``gait`` says up to ``leg_height``."""

    radius: float = TORSO_RADIUS
    gait: GaitConfig = GaitConfig()
    leg_height: float = LEG_HEIGHT

    def __post_init__(self) -> None:
        super().__post_init__()
        check_number("crowd.leg_height", self.leg_height, 0.0, self.height, low_open=True)
        if not isinstance(self.gait, GaitConfig):
            raise TypeError(f"crowd.gait must be a GaitConfig, got {self.gait!r}")


@dataclass(frozen=True)
class DynamicShapes:
    """Moving shapes at one instant, for the sensors: circles (discs and torsos), boxes and legs, with their obstacle
    indices. A circle is seen from ``circle_above`` (m, 0 for a disc, a torso's leg height) upward; a leg below
    ``leg_tops``."""

    circle_centres: np.ndarray
    circle_radii: np.ndarray
    circle_ids: np.ndarray
    box_centres: np.ndarray
    box_headings: np.ndarray
    box_half_sizes: np.ndarray
    """(B, 2) half length (along the heading) and half width."""
    box_ids: np.ndarray
    circle_above: np.ndarray | None = None
    """(C,) height from which each circle is seen (None: all from the floor)."""
    circle_is_person: np.ndarray | None = None
    """(C,) whether each circle belongs to a person (None: none does)."""
    leg_centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    leg_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    leg_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    leg_tops: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def box_corners(self) -> np.ndarray:
        """(B, 4, 2) counter-clockwise corners of the boxes."""
        return box_corners(self.box_centres, self.box_headings, self.box_half_sizes)

    def circle_persons(self) -> np.ndarray:
        """(C,) whether each circle belongs to a person (empty when none does)."""
        return self.circle_is_person if self.circle_is_person is not None else np.zeros(0, dtype=bool)

    @property
    def has_legs(self) -> bool:
        return self.leg_radii.shape[0] > 0

    def cut_at(self, height: float) -> DynamicShapes:
        """The shapes a plane ``height`` (m) above the floor cuts: discs, boxes, legs below their top and torsos
        above it; legs are circles then (ids: their persons')."""
        if not self.has_legs:
            return self
        above = self.circle_above if self.circle_above is not None else np.zeros(self.circle_radii.shape[0])
        circles = above <= height
        legs = self.leg_tops > height
        persons = self.circle_persons()
        return DynamicShapes(
            np.concatenate((self.circle_centres[circles], self.leg_centres[legs])),
            np.concatenate((self.circle_radii[circles], self.leg_radii[legs])),
            np.concatenate((self.circle_ids[circles], self.leg_ids[legs])),
            self.box_centres, self.box_headings, self.box_half_sizes, self.box_ids,
            circle_is_person=np.concatenate((persons[circles] if persons.shape[0] else circles[:0], legs[legs])),
        )


class Obstacles:
    """All moving obstacles of an episode: scripted ones (closed-form legs) first, then the crowd.

    Persons' feet are advanced by :meth:`step_gait` once per physics step;
    ``feet`` (P, 2, 2) holds them now, ``feet_before`` a step earlier and
    ``planted`` (P, 2) which are in stance, in the order of ``person_ids``.
    """

    def __init__(
        self, specs: Sequence[ObstacleSpec], crowd: CrowdSpec | None, rng: np.random.Generator,
        horizon: float, static_map: StaticMap, physics_dt: float, robot_radius: float,
    ) -> None:
        self.specs = tuple(specs)
        self.timeline = Timeline.from_legs([s.behaviour.legs(rng, horizon, static_map, s.bounding_radius) for s in specs])
        self.crowd = crowd.simulation(physics_dt, static_map, robot_radius) if crowd is not None else None
        n_crowd = len(crowd) if crowd is not None else 0
        self.n_scripted = len(self.specs)
        self.count = self.n_scripted + n_crowd
        is_box = [s.shape == "box" for s in specs] + [False] * n_crowd
        self.is_box = np.array(is_box, dtype=bool)
        self.radii = np.array([s.radius for s in specs] + ([crowd.radius] * n_crowd if crowd else []), dtype=float)
        self.half_sizes = np.array([(s.length / 2, s.width / 2) for s in specs] + [(0.0, 0.0)] * n_crowd).reshape(-1, 2)
        self.heights = np.array([s.height for s in specs] + ([crowd.height] * n_crowd if crowd else []), dtype=float)
        crowd_persons = isinstance(crowd, PersonCrowdSpec)
        self.is_person = np.array([s.shape == "person" for s in specs] + [crowd_persons] * n_crowd, dtype=bool)
        self.person_ids = np.flatnonzero(self.is_person)
        gaits = [s.gait for s in specs if s.shape == "person"] + ([crowd.gait] * n_crowd if crowd_persons else [])
        leg_heights = [s.leg_height for s in specs] + ([crowd.leg_height] * n_crowd if crowd_persons else [0.0] * n_crowd)
        self.leg_heights = np.where(self.is_person, np.array(leg_heights, dtype=float).reshape(-1), 0.0)
        self._gait_configs = gaits
        # Radius of the smallest circle around each obstacle, for clearances and the oracle.
        self.bounding_radii = np.where(self.is_box, np.hypot(self.half_sizes[:, 0], self.half_sizes[:, 1]), self.radii)
        self.widths = np.where(self.is_box, 2 * self.half_sizes[:, 1], 2 * self.radii)
        self.circle_ids = np.flatnonzero(~self.is_box)
        self.box_ids = np.flatnonzero(self.is_box)
        self.circle_radii = self.radii[self.circle_ids]
        self.box_half_sizes = self.half_sizes[self.box_ids]
        # Scenes of circles only skip the box selections.
        self._only_circles = not self.is_box.any()
        self._no_box_centres, self._no_box_headings = np.zeros((0, 2)), np.zeros(0)
        self._crowd_time = 0.0
        self._crowd_headings = self._initial_crowd_headings()
        self._gaits: list[tuple[np.ndarray, Gait]] = []
        self.feet = np.zeros((len(self.person_ids), 2, 2))
        self.planted = np.ones((len(self.person_ids), 2), dtype=bool)
        if len(self.person_ids):
            self._start_gaits()
        self.feet_before = self.feet.copy()
        self._leg_radii = np.repeat([g.leg_radius for g in gaits], 2).astype(float)
        self._leg_ids = np.repeat(self.person_ids, 2)
        self._leg_tops = np.repeat(self.leg_heights[self.person_ids], 2)
        self._circle_above = self.leg_heights[self.circle_ids]
        self._circle_is_person = self.is_person[self.circle_ids]

    def _initial_crowd_headings(self) -> np.ndarray:
        """Crowd members face their goals at first."""
        if self.crowd is None:
            return np.zeros(0)
        to_goal = self.crowd.goals - self.crowd.positions
        return np.arctan2(to_goal[:, 1], to_goal[:, 0])

    def _start_gaits(self) -> None:
        """One :class:`Gait` per distinct gait configuration, persons standing at their places at t = 0."""
        positions, _, headings = self.state(0.0)
        by_config: dict[GaitConfig, list[int]] = {}
        for k, config in enumerate(self._gait_configs):
            by_config.setdefault(config, []).append(k)
        for config, rows in by_config.items():
            rows_array = np.array(rows, dtype=np.intp)
            ids = self.person_ids[rows_array]
            self._gaits.append((rows_array, Gait(config, positions[ids], headings[ids])))
        self._gather_feet()

    def _gather_feet(self) -> None:
        for rows, gait in self._gaits:
            self.feet[rows] = gait.feet
            self.planted[rows] = gait.planted

    def step_gait(self, dt: float, positions: np.ndarray, velocities: np.ndarray, headings: np.ndarray) -> None:
        """Move the persons' feet over one physics step of ``dt`` s to the bodies' state at its end."""
        if not self._gaits:
            return
        self.feet_before = self.feet.copy()
        for rows, gait in self._gaits:
            ids = self.person_ids[rows]
            gait.update(dt, positions[ids], velocities[ids], headings[ids])
        self._gather_feet()

    def feet_at(self, fraction: float) -> np.ndarray:
        """(P, 2, 2) feet a ``fraction`` (0..1) of the way through the last physics step."""
        if fraction >= 1.0 or not self._gaits:
            return self.feet
        return self.feet_before + fraction * (self.feet - self.feet_before)

    def step_crowd(self, t_end: float, robot_position: tuple[float, float], robot_velocity: tuple[float, float]) -> None:
        """Advance the ORCA crowd to ``t_end`` (one physics step)."""
        if self.crowd is not None:
            self.crowd.step(robot_position, robot_velocity)
            v = self.crowd.velocities
            # A member standing still keeps facing where it last walked.
            moving = np.hypot(v[:, 0], v[:, 1]) > 1e-6
            self._crowd_headings = np.where(moving, np.arctan2(v[:, 1], v[:, 0]), self._crowd_headings)
        self._crowd_time = t_end

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (N, 2), velocities (N, 2) and headings (N,) at ``t`` (within the last physics step for a crowd)."""
        positions, velocities, headings = self.timeline.state(t)
        if self.crowd is None:
            return positions, velocities, headings
        fraction = 1.0 - (self._crowd_time - t) / self.crowd.dt
        crowd_positions = self.crowd.positions_at(min(max(fraction, 0.0), 1.0))
        return (
            np.concatenate((positions, crowd_positions)),
            np.concatenate((velocities, self.crowd.velocities)),
            np.concatenate((headings, self._crowd_headings)),
        )

    def shapes(self, positions: np.ndarray, headings: np.ndarray, feet: np.ndarray | None = None) -> DynamicShapes:
        """The sensor-visible shapes of obstacles at the given state, persons' legs at ``feet`` (default: now)."""
        boxes = self.box_ids
        if self._only_circles:
            circles = DynamicShapes(
                positions, self.circle_radii, self.circle_ids,
                self._no_box_centres, self._no_box_headings, self.box_half_sizes, boxes,
            )
        else:
            circles = DynamicShapes(
                positions[self.circle_ids], self.circle_radii, self.circle_ids,
                positions[boxes], headings[boxes], self.box_half_sizes, boxes,
            )
        if not self._gaits:
            return circles
        legs = (self.feet if feet is None else feet).reshape(-1, 2)
        return replace(
            circles, circle_above=self._circle_above, circle_is_person=self._circle_is_person,
            leg_centres=legs, leg_radii=self._leg_radii, leg_ids=self._leg_ids, leg_tops=self._leg_tops,
        )


__all__ = [
    "DynamicShapes", "LEG_HEIGHT", "ObstacleSpec", "Obstacles", "PAPER_OBJECT_WIDTH", "PersonCrowdSpec", "SHAPES",
    "Shape", "TORSO_RADIUS",
]
