"""The dipole flow-field planner as a policy, fed by detected or true object states; also its base field alone."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from agents.envs import Perception
from agents.policy import Policy, holonomic_action, objects_of, robot_state, unicycle_action
from agents.scene import Scene
from flowfield import ControllerConfig, FlowFieldConfig, FlowFieldPlanner, HolonomicController, UnicycleController

REVERSE_SPEED = 0.4
"""Backing-away speed of the flow-field controller (m/s), capped by the robot's own reverse limit."""


class FlowFieldPolicy(Policy):
    """Follows the flow field of :class:`flowfield.FlowFieldPlanner`.

    ``dipoles=False`` gives the base flow field (global path + static
    repulsion) that ignores moving objects. ``config`` defaults to this
    project's field; ``FlowFieldConfig.published()`` is the method as published.
    """

    def __init__(self, perception: Perception = "detector", config: FlowFieldConfig | None = None,
                 dipoles: bool = True, name: str = "flowfield") -> None:
        self.perception = perception
        self.config = config or FlowFieldConfig()
        self.dipoles = dipoles
        self.name = name
        self._planner: FlowFieldPlanner | None = None
        self._planner_key: tuple[str, float, str, float, float] | None = None

    def reset(self, scene: Scene) -> None:
        super().reset(scene)
        robot = scene.robot
        key = (scene.map_key, robot.radius, robot.kinematics, robot.max_speed, robot.max_angular_speed)
        if self._planner is None or key != self._planner_key:
            # The grid router's distance fields depend only on the map and the robot: reuse them across episodes.
            controller_config = ControllerConfig(
                v_max=robot.max_speed, w_max=robot.max_angular_speed,
                reverse_speed=min(REVERSE_SPEED, robot.max_reverse_speed),
            )
            kind = UnicycleController if robot.kinematics == "unicycle" else HolonomicController
            self._planner = FlowFieldPlanner(scene.grid(), robot.radius, self.config, kind(controller_config))
            self._planner_key = key
        self._planner.set_goal(scene.start_pose[:2], scene.goal)

    def predict(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        planner, robot = self._planner, self.scene.robot
        if planner is None:
            raise RuntimeError("call reset(scene) before predict()")
        pose, velocity = robot_state(info, robot)
        if self.dipoles:
            objects = objects_of(info, self.perception)
            command = planner.command(pose, velocity, objects.positions, objects.velocities)
        else:
            command = planner.command(pose, velocity)
        if robot.kinematics == "unicycle":
            return unicycle_action(command[0], command[1], robot)
        return holonomic_action(np.array(command), pose[2], robot)


__all__ = ["FlowFieldPolicy", "REVERSE_SPEED"]
