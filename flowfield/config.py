"""Settings of the flow field and of the controllers, with presets named after their source."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal, Mapping

from detector.validation import check_bool, check_choice, check_int, check_number, from_mapping

PassSide = Literal["none", "right", "left"]
RobotMoment = Literal["velocity", "intent"]
GovernorReference = Literal["field", "base"]

@dataclass(frozen=True)
class FlowFieldConfig:
    """Gains of the combined field and the switches of this project's fixes; validated at construction.

    Distances in metres, speeds in m/s; forces are dimensionless (the
    attraction to the path has magnitude ~1). :meth:`published` is the method
    as published (base field + Khatib repulsion + thresholded dipoles);
    the default constructor is this project's form with every fix switched on.
    """

    path_lookahead: float = 0.8
    """The path tangent at a point is taken towards the path point this far ahead (arc length)."""
    path_margin: float = 0.3
    """Fix: the global route keeps this much clearance (m, robot edge to obstacle) where it can, through the
    middle of doors and corridors, instead of grazing the inflated corners (0: the shortest route, published)."""
    static_gain: float = 1.5
    """Repulsion from the map and from lidar returns at contact."""
    static_influence: float = 1.0
    """Clearance (obstacle surface to robot edge) beyond which the map and lidar do not repel."""
    static_rho_max: float = 1.25
    """The published repulsion's ``d_max``: the shape parameter of ``(1/rho - 1/rho_max)^2``."""
    dipole_rho: float = 1.0
    """Strength ``rho`` of the dipole force (m^(4 gamma) s^2 / m^2)."""
    dipole_gamma: float = 1.0
    """Distance exponent: the force falls as ``1/r^(4 gamma)``."""
    dipole_gain: float = 1.0
    """Largest magnitude of the summed dipole force after normalisation or saturation."""
    dipole_threshold: float = 0.05
    """Published form: a summed dipole force weaker than this is ignored, a stronger one is normalised."""
    dipole_saturation: float = 0.3
    """Smooth form: raw dipole magnitude at which the force reaches tanh(1) of ``dipole_gain``."""
    dipole_softening: float = 0.3
    """Smooth form: distance added in quadrature to the separation so 1/r^4 stays finite up close."""
    robot_moment: RobotMoment = "intent"
    """Fix: the robot's dipole moment is its intended velocity (``v_max`` along the base field) instead of
    its measured velocity (``velocity``: published), which vanishes when it stops and feeds its own jitter back."""
    object_radius: float = 0.3
    """Radius assumed for every moving object (used for clearances and the core)."""
    object_core: bool = True
    """Fix: a speed-independent repulsive core around every object, so stopped objects are still avoided."""
    core_gain: float = 1.5
    """Core repulsion at contact."""
    core_influence: float = 1.0
    """Clearance beyond which an object's core does not repel."""
    core_horizon: float = 1.5
    """The core covers the object's straight path over this many seconds ahead (0: a disk at its position)."""
    ttc_horizon: float = 0.0
    """Fix: time-to-collision weighting (s; 0: off, published). Each object's dipole and core are scaled by
    :func:`flowfield.fields.meeting_weights`: how close and how soon the robot, moving at its intended velocity,
    would pass it within this horizon; objects it would pass wide, or only later, or that move away neither
    repel it nor slow it down."""
    ttc_margin: float = 0.5
    """Time-to-collision weighting: an object passed with a gap (m, edge to edge) wider than this has no weight."""
    relative_core: bool = False
    """Fix: an object's core is swept along its velocity relative to the robot's intended velocity (the way it
    comes at the robot) instead of its own velocity (``object_core``)."""
    pass_side: PassSide = "right"
    """Fix: side to pass on when the dynamic repulsion opposes the way forward (``none``: published)."""
    pass_behind_speed: float = 0.25
    """Objects crossing sideways faster than this (m/s, relative) are passed behind instead of on ``pass_side``."""
    tangential_gain: float = 1.0
    """Sideways push per unit of dynamic repulsion that opposes the way forward."""
    smooth_dipole: bool = True
    """Fix: tanh saturation and a continuous reflection instead of threshold + normalise + sign flip."""
    progress_preserving_repulsion: bool = True
    """Fix: near the path, the map never pushes back along it, so no minimum forms before the goal."""
    path_trust_distance: float = 0.5
    """Progress-preserving repulsion fades out linearly until the robot is this far from the path."""
    lidar_map_tolerance: float = 0.15
    """Progress-preserving repulsion: lidar returns this close to a mapped obstacle count as the map."""
    replan_distance: float = 1.0
    """Plan again from the robot's position when it is farther than this from the path."""
    governor_horizon: float = 3.0
    """Fix: time-to-collision governor (s; 0: off, published). The field's command is held this long against
    objects moving at constant velocity; if it meets one, the nearest command that stays clear is used instead."""
    governor_step: float = 0.1
    """Governor: paths are checked at this time step (s)."""
    governor_reference: GovernorReference = "field"
    """Governor: when the field's command meets an object, the clear alternative nearest the field's command
    (``field``) is used, or the one nearest the base field's (``base``: along the path at the allowed speed,
    the most progress), so detours the object terms asked for are not kept once the way is clear."""
    governor_headings: int = 16
    """Governor: headings of a holonomic robot's alternatives (each at 1/3, 2/3 and all of ``v_max``)."""
    governor_margin: float = 0.12
    """Governor: gap (m) between the robot's edge and an object's edge that counts as meeting it."""
    goal_fade_distance: float = 1.5
    """Fix: within this distance of the goal (m; 0: off, published) the repulsion of objects and lidar returns
    fades to zero with the squared distance, so a person standing near the goal does not hold the robot off it
    (the governor still keeps the robot clear of them)."""
    lidar_range: float = 3.0
    """Fix: the caller passes the lidar returns within this distance (m; 0: none, published); they repel, and the
    governor avoids the nearest of them: objects the detector does not report (standing, occluded, not yet
    tracked). Read by :class:`agents.policies.flow_field.FlowFieldPolicy`, which has the scan."""
    lidar_object_tolerance: float = 0.15
    """Fix: lidar returns within this distance (m) of a perceived object's edge are that object and are not
    avoided a second time as standing points (0: off, published)."""
    governor_lidar_points: int = 16
    """Governor: how many of the nearest lidar returns (not explained by the map) it checks paths against."""
    memory_hold: float = 1.0
    """Fix: an object that drops out of perception is kept this long (s; 0: off, published), predicted at
    constant velocity (:class:`flowfield.object_memory.ObjectMemory`, run by the caller that knows the time)."""
    memory_gate: float = 0.8
    """Memory: a report within this distance (m) of a remembered object's prediction is that object."""
    name: str = "default"

    def __post_init__(self) -> None:
        for name in ("path_lookahead", "static_gain", "static_influence", "dipole_rho",
                     "dipole_gamma", "dipole_gain", "dipole_saturation", "object_radius",
                     "core_gain", "core_influence", "pass_behind_speed", "path_trust_distance",
                     "replan_distance", "governor_step", "memory_gate", "ttc_margin"):
            check_number(name, getattr(self, name), 0.0, math.inf, low_open=True)
        check_number("static_rho_max", self.static_rho_max, 1.0, math.inf, low_open=True)
        for name in ("dipole_threshold", "dipole_softening", "core_horizon", "tangential_gain",
                     "lidar_map_tolerance", "governor_horizon", "governor_margin", "memory_hold",
                     "goal_fade_distance", "lidar_range", "lidar_object_tolerance", "path_margin",
                     "ttc_horizon"):
            check_number(name, getattr(self, name), 0.0, math.inf)
        check_int("governor_lidar_points", self.governor_lidar_points, 0, 10_000)
        check_int("governor_headings", self.governor_headings, 4, 360)
        check_choice("governor_reference", self.governor_reference, ("field", "base"))
        for name in ("object_core", "relative_core", "smooth_dipole", "progress_preserving_repulsion"):
            check_bool(name, getattr(self, name))
        if self.robot_moment not in ("velocity", "intent"):
            raise ValueError(f"robot_moment must be 'velocity' or 'intent', got {self.robot_moment!r}")
        if self.pass_side not in ("none", "right", "left"):
            raise ValueError(f"pass_side must be 'none', 'right' or 'left', got {self.pass_side!r}")
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a string, got {self.name!r}")

    @classmethod
    def published(cls, **overrides: Any) -> FlowFieldConfig:
        """The dipole flow field as published: every fix of this project switched off."""
        return cls.from_dict(
            dict(object_core=False, pass_side="none", smooth_dipole=False, robot_moment="velocity",
                 progress_preserving_repulsion=False, governor_horizon=0.0, ttc_horizon=0.0, memory_hold=0.0,
                 goal_fade_distance=0.0, lidar_range=0.0, lidar_object_tolerance=0.0, path_margin=0.0,
                 name="published")
            | overrides
        )

    @classmethod
    def crowd(cls, **overrides: Any) -> FlowFieldConfig:
        """For a holonomic robot in an open crowd (CrowdNav's circle crossing): objects repel only when the
        robot would meet them soon.

        Time-to-collision weighting, cores swept relative to the robot, and a governor choosing among 32
        holonomic headings with a wider margin (people who do not see the robot swerve round each other).
        Measured on ``crowdnav_circle`` only: with the ``ControllerConfig.full_speed`` laws about 1.8 s
        faster to the goal than the default, at the cost of a closer pass and more collisions with detected
        people. Ranking the governor's alternatives by the base field (``governor_reference="base"``) is
        faster still with true object states but collides more often with detected ones.
        """
        return cls.from_dict(
            dict(ttc_horizon=3.0, ttc_margin=0.6, relative_core=True, governor_headings=32, governor_margin=0.15,
                 name="crowd")
            | overrides
        )

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> FlowFieldConfig:
        """Build from a mapping; unknown keys raise an error listing the valid ones."""
        return from_mapping(cls, values)

    def replace(self, **changes: Any) -> FlowFieldConfig:
        """A copy with some fields changed (validated, unknown keys rejected)."""
        return from_mapping(FlowFieldConfig, dataclasses.asdict(self) | changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ControllerConfig:
    """Limits and speed laws turning a field vector into a velocity command (SI units)."""

    v_max: float = 0.8
    """Largest forward (unicycle) or planar (holonomic) speed."""
    w_max: float = 1.5
    """Largest turn rate of a unicycle (rad/s)."""
    heading_gain: float = 2.5
    """Turn rate per radian of heading error (1/s), before the ``w_max`` bound."""
    turn_in_place_angle: float = 1.3
    """Unicycle: stop and turn on the spot when the heading error exceeds this (rad)."""
    slow_clearance: float = 0.4
    """Speed is scaled by tanh(clearance / slow_clearance)."""
    min_speed_fraction: float = 0.15
    """Floor of the clearance slow-down, so a robot touching an obstacle can still drive away."""
    slow_goal_distance: float = 0.6
    """Speed is scaled by tanh(distance to goal / slow_goal_distance)."""
    field_speed_scale: float = 0.15
    """Speed is scaled by tanh(|F| / field_speed_scale): a vanishing field stops the robot instead of jittering."""
    goal_tolerance: float = 0.15
    """The goal counts as reached within this distance; the command is then zero."""
    reverse_speed: float = 0.4
    """Unicycle: back away at up to this speed when the field points behind while the path is ahead (0: never)."""
    max_acceleration: float = 2.0
    """The robot's largest acceleration (m/s^2): the governor's paths reach a command's speed no faster."""
    name: str = "default"

    def __post_init__(self) -> None:
        for name in ("v_max", "w_max", "heading_gain", "slow_clearance", "slow_goal_distance",
                     "field_speed_scale", "goal_tolerance", "max_acceleration"):
            check_number(name, getattr(self, name), 0.0, math.inf, low_open=True)
        check_number("turn_in_place_angle", self.turn_in_place_angle, 0.0, math.pi, low_open=True)
        check_number("min_speed_fraction", self.min_speed_fraction, 0.0, 1.0)
        check_number("reverse_speed", self.reverse_speed, 0.0, math.inf)
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a string, got {self.name!r}")

    @classmethod
    def full_speed(cls, **overrides: Any) -> ControllerConfig:
        """For a robot that reaches any velocity within a control step and has the governor checking every step:
        no slowing down in advance, only within a few centimetres of contact, at the goal and in a vanishing field."""
        return cls.from_dict(dict(slow_clearance=0.02, slow_goal_distance=0.2, field_speed_scale=0.05,
                                  name="full_speed") | overrides)

    @classmethod
    def published(cls, **overrides: Any) -> ControllerConfig:
        """The published controller: stop and turn on the spot, never reverse."""
        return cls.from_dict(dict(reverse_speed=0.0, name="published") | overrides)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ControllerConfig:
        """Build from a mapping; unknown keys raise an error listing the valid ones."""
        return from_mapping(cls, values)

    def replace(self, **changes: Any) -> ControllerConfig:
        """A copy with some fields changed (validated, unknown keys rejected)."""
        return from_mapping(ControllerConfig, dataclasses.asdict(self) | changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
