"""The dipole flow-field planner as a policy, fed by detected or true object states; also its base field alone."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from agents.envs import Perception
from agents.policies.interface import Policy, holonomic_action, lidar_points, objects_of, robot_state, unicycle_action
from agents.scene import Scene
from detector.validation import check_bool
from flowfield import ControllerConfig, FlowFieldConfig, FlowFieldPlanner, HolonomicController, UnicycleController
from flowfield.object_memory import ObjectMemory
from mof_env import RobotConfig

REVERSE_SPEED = 0.4
"""Backing-away speed of the flow-field controller (m/s), capped by the robot's own reverse limit."""


class FlowFieldPolicy(Policy):
    """Follows the flow field of :class:`flowfield.FlowFieldPlanner`.

    ``dipoles=False`` gives the base flow field (global path + static
    repulsion) that ignores moving objects. ``config`` defaults to this
    project's field; ``FlowFieldConfig.published()`` is the method as published.
    ``agile=True`` is for a robot that :func:`is_agile` (CrowdNav's): the
    controller gets the ``ControllerConfig.full_speed()`` speed laws and
    ``config`` defaults to ``FlowFieldConfig.crowd()``, faster through a crowd
    but closer to people, and so more often hit when perception errs.
    With ``config.memory_hold`` > 0 objects that drop out of perception are
    remembered (:class:`flowfield.object_memory.ObjectMemory`); with
    ``config.lidar_range`` > 0 the returns of the step's scan (``info["scan"]``,
    when the environment gives it) within that range go to the planner too.
    """

    def __init__(self, perception: Perception = "detector", config: FlowFieldConfig | None = None,
                 dipoles: bool = True, name: str = "flowfield", agile: bool = False) -> None:
        check_bool("agile", agile)
        self.perception = perception
        self.agile = agile
        self.config = config or (FlowFieldConfig.crowd() if agile else FlowFieldConfig())
        self.dipoles = dipoles
        self.name = name
        self._planner: FlowFieldPlanner | None = None
        self._planner_key: tuple[str, float, str, float, float, float] | None = None
        self._memory = ObjectMemory(self.config.memory_hold, self.config.memory_gate)

    def reset(self, scene: Scene) -> None:
        super().reset(scene)
        robot = scene.robot
        if self.agile and not is_agile(robot, scene.control_dt):
            raise ValueError(f"agile=True needs a holonomic robot that reaches any velocity within a control step "
                             f"({scene.control_dt} s), got a {robot.kinematics} robot with max_speed {robot.max_speed} "
                             f"m/s and max_acceleration {robot.max_acceleration} m/s^2")
        key = (scene.map_key, robot.radius, robot.kinematics, robot.max_speed, robot.max_angular_speed,
               robot.max_acceleration)
        if self._planner is None or key != self._planner_key:
            # The grid router's distance fields depend only on the map and the robot: reuse them across episodes.
            limits = dict(v_max=robot.max_speed, w_max=robot.max_angular_speed,
                          reverse_speed=min(REVERSE_SPEED, robot.max_reverse_speed),
                          max_acceleration=robot.max_acceleration)
            controller_config = ControllerConfig.full_speed(**limits) if self.agile else ControllerConfig(**limits)
            kind = UnicycleController if robot.kinematics == "unicycle" else HolonomicController
            self._planner = FlowFieldPlanner(scene.grid(), robot.radius, self.config, kind(controller_config))
            self._planner_key = key
        self._planner.set_goal(scene.start_pose[:2], scene.goal)
        self._memory.reset()

    def predict(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        planner, robot = self._planner, self.scene.robot
        if planner is None:
            raise RuntimeError("call reset(scene) before predict()")
        pose, velocity = robot_state(info, robot)
        if self.dipoles:
            objects = objects_of(info, self.perception)
            positions, velocities, radii = objects.positions, objects.velocities, objects.radii
            if self.config.memory_hold > 0.0:
                positions, velocities, radii = self._memory.update(float(info["time"]), positions, velocities, radii)
            lidar = lidar_points(info, self.config.lidar_range) if self.config.lidar_range > 0.0 else None
            command = planner.command(pose, velocity, positions, velocities, lidar, obj_radii=radii)
        else:
            command = planner.command(pose, velocity)
        if robot.kinematics == "unicycle":
            return unicycle_action(command[0], command[1], robot)
        return holonomic_action(np.array(command), pose[2], robot)


def is_agile(robot: RobotConfig, control_dt: float) -> bool:
    """Whether ``robot`` is holonomic and reaches any velocity within one control step of ``control_dt`` s.

    Such a robot (CrowdNav's, whose velocity is set every step) can leave the
    way of anyone at the next step, so it need not slow down in advance: the
    governor checks its way every step.
    """
    return robot.kinematics == "holonomic" and 2.0 * robot.max_speed <= robot.max_acceleration * control_dt


__all__ = ["FlowFieldPolicy", "REVERSE_SPEED", "is_agile"]
