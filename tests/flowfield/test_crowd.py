"""The crowd settings: time-to-collision weights, cores swept relative to the robot, the governor's reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowfield import ControllerConfig, FlowFieldConfig, FlowFieldPlanner, HolonomicController, StaticMap
from flowfield.fields import PairGeometry, meeting_weights, object_core
from flowfield.governor import choose, holonomic_candidates

ROBOT_RADIUS = 0.25
CROWD = FlowFieldConfig.crowd()
WEIGHTS = FlowFieldConfig(ttc_horizon=3.0, ttc_margin=0.3)


def _weight(obj, velocity, robot_velocity=(1.0, 0.0), config=WEIGHTS) -> float:
    pairs = PairGeometry.of(np.zeros((1, 2)), np.array([obj], float))
    return float(meeting_weights(pairs, np.array([robot_velocity], float), np.array([velocity], float),
                                 ROBOT_RADIUS, config)[0, 0])


def test_meeting_weights_by_hand():
    # head-on 3 m ahead, closing at 2 m/s: they meet at 1.5 s of the 3 s horizon
    assert _weight((3.0, 0.0), (-1.0, 0.0)) == pytest.approx(0.5)
    # the same object passing 2 m to the side: the gap then (2 - 0.3 - 0.25) is wider than the 0.3 m margin
    assert _weight((3.0, 2.0), (-1.0, 0.0)) == 0.0
    # passing with a 0.15 m gap at 1.5 s: half the margin, half the horizon left
    assert _weight((3.0, 0.7), (-1.0, 0.0)) == pytest.approx(0.5 * 0.5)
    # moving away ahead, faster than the robot: the closest approach is now, 2.45 m
    assert _weight((3.0, 0.0), (1.5, 0.0)) == 0.0
    # moving away but touching now: full weight
    assert _weight((0.5, 0.0), (1.5, 0.0)) == 1.0
    # meeting only after the horizon (6 m ahead, closing at 1 m/s)
    assert _weight((6.55, 0.0), (0.0, 0.0)) == 0.0


def test_a_relative_core_sweeps_along_the_way_the_object_comes_at_the_robot():
    cfg = FlowFieldConfig(object_radius=0.3, core_gain=1.5, core_influence=1.0, core_horizon=2.0)
    robot = np.zeros((1, 2))
    # a slower person 2.05 m ahead walking the robot's way at 0.5 m/s: its own sweep runs away from the robot,
    # while relatively it comes at the robot, the sweep ending 1.05 m away (gap 0.5 m)
    ahead, along, robot_v = np.array([[2.05, 0.0]]), np.array([[0.5, 0.0]]), np.array([[1.0, 0.0]])
    assert np.allclose(object_core(robot, ahead, along, ROBOT_RADIUS, cfg), 0.0)
    relative = object_core(robot, ahead, along, ROBOT_RADIUS, cfg, robot_velocities=robot_v)
    np.testing.assert_allclose(relative[0], [-1.5 * 0.5**2, 0.0], atol=1e-12)
    # walking the robot's way at its speed: relatively it stands still, felt at its position only (gap 1.5 m)
    assert np.allclose(object_core(robot, ahead, robot_v, ROBOT_RADIUS, cfg, robot_velocities=robot_v), 0.0)


def _planner(config: FlowFieldConfig) -> FlowFieldPlanner:
    walls = np.array([[[0, 0], [20, 0]], [[20, 0], [20, 20]], [[20, 20], [0, 20]], [[0, 20], [0, 0]]], float)
    static_map = StaticMap.from_geometry(walls, bounds=(-0.2, -0.2, 20.2, 20.2), resolution=0.05)
    planner = FlowFieldPlanner(static_map, ROBOT_RADIUS, config,
                               HolonomicController(ControllerConfig.full_speed(v_max=1.0)))
    planner.set_goal((10.0, 5.0), (10.0, 15.0))
    return planner


def _command(config: FlowFieldConfig, positions=None, velocities=None) -> np.ndarray:
    pose, velocity = (10.0, 5.0, math.pi / 2), (0.0, 1.0)
    if positions is None:
        return np.array(_planner(config).command(pose, velocity))
    return np.array(_planner(config).command(pose, velocity, np.array(positions, float),
                                             np.array(velocities, float)))


def test_a_person_walking_away_ahead_neither_slows_nor_turns_the_robot():
    # reproducer: on the circle crossing the robot slowed and swerved for people walking its way ahead of it
    away = ([[10.0, 6.2]], [[0.0, 1.2]])
    alone = _command(CROWD)
    np.testing.assert_allclose(_command(CROWD, *away), alone)
    assert np.hypot(*alone) == pytest.approx(1.0, abs=1e-3)
    default = _command(FlowFieldConfig(), *away)
    assert abs(math.atan2(default[0], default[1])) > 0.5           # the default swerves off the way to the goal


def _gap_over(command, positions, velocities, seconds=3.0) -> float:
    """Smallest edge gap (m) over ``seconds`` if the robot held ``command`` and the person its velocity."""
    t = np.linspace(0.0, seconds, 301)[:, None]
    robot = np.array([10.0, 5.0]) + np.asarray(command) * t
    return float((np.hypot(*(np.asarray(positions) + np.asarray(velocities) * t - robot).T) - 0.3 - ROBOT_RADIUS).min())


def test_a_head_on_person_still_makes_the_robot_yield():
    head_on = (np.array([[10.0, 8.0]]), np.array([[0.0, -1.0]]))
    command = _command(CROWD, *head_on)
    assert _gap_over(_command(CROWD), *head_on) < 0.0              # the straight way meets them
    assert _gap_over(command, *head_on) > CROWD.governor_margin    # the chosen one stays clear
    assert abs(command[0]) > 0.2                                   # by stepping aside


def test_a_crossing_person_is_passed_behind():
    # a person crossing from the left 2 m ahead, at the robot's speed: both would reach (10, 7) in 2 s
    crossing = (np.array([[8.0, 7.0]]), np.array([[1.0, 0.0]]))
    command = _command(CROWD, *crossing)
    assert _gap_over(command, *crossing) > CROWD.governor_margin
    assert command[0] < 0.0                                        # towards the side the person comes from


def test_the_governor_ranks_alternatives_by_the_reference():
    candidates = np.array([[0.5, 0.0], [0.0, 1.0], [1.0, 0.5], [0.0, 0.0]])
    contact = np.array([1.0, math.inf, math.inf, math.inf])
    scale = np.ones(2)
    assert choose(candidates, contact, scale) == 3                         # nearest the field's command
    assert choose(candidates, contact, scale, reference=(0.0, 1.0)) == 1   # nearest the base field's
    assert choose(candidates, np.full(4, math.inf), scale, reference=(0.0, 1.0)) == 0   # the field's, when clear


def test_holonomic_candidates_have_the_asked_headings():
    commands = holonomic_candidates((0.0, 1.0), 1.0, 32).commands
    assert len(commands) == 5 + 3 * 32
    ring = commands[5:]
    np.testing.assert_allclose(np.hypot(*ring[-32:].T), 1.0)
    assert len(np.unique(np.round(np.arctan2(ring[:, 1], ring[:, 0]), 9))) == 32


def test_the_crowd_preset_and_published_form():
    assert (CROWD.ttc_horizon, CROWD.relative_core, CROWD.governor_headings) == (3.0, True, 32)
    published = FlowFieldConfig.published()
    assert (published.ttc_horizon, published.relative_core, published.governor_reference) == (0.0, False, "field")
    assert FlowFieldConfig().ttc_horizon == 0.0
    full = ControllerConfig.full_speed(v_max=1.0)
    assert full.v_max == 1.0 and full.slow_clearance < ControllerConfig().slow_clearance


@pytest.mark.parametrize(("changes", "error", "words"), [
    ({"ttc_horizon": -1.0}, ValueError, "ttc_horizon"),
    ({"ttc_horizon": math.inf}, ValueError, "ttc_horizon"),
    ({"ttc_margin": 0.0}, ValueError, "ttc_margin"),
    ({"governor_headings": 2}, ValueError, "governor_headings"),
    ({"governor_headings": 8.5}, TypeError, "governor_headings"),
    ({"governor_reference": "goal"}, ValueError, "governor_reference"),
    ({"relative_core": "yes"}, TypeError, "relative_core"),
])
def test_bad_crowd_settings_are_named(changes, error, words):
    with pytest.raises(error, match=words):
        FlowFieldConfig.crowd(**changes)


def test_only_a_holonomic_robot_that_changes_velocity_within_a_step_is_agile():
    from agents.policies.flow_field import is_agile
    from mof_env import RobotConfig

    crowdnav = RobotConfig(radius=0.3, kinematics="holonomic", max_speed=1.0, max_acceleration=1000.0)
    assert is_agile(crowdnav, 0.25)
    assert not is_agile(RobotConfig(radius=0.3, kinematics="holonomic", max_speed=1.0, max_acceleration=2.0), 0.25)
    assert not is_agile(RobotConfig(radius=0.3, max_speed=1.0, max_acceleration=1000.0), 0.25)


def test_the_policy_takes_agile_as_a_bool():
    from agents.policies.flow_field import FlowFieldPolicy

    with pytest.raises(TypeError, match="agile"):
        FlowFieldPolicy("oracle", agile="yes")


def test_an_agile_policy_runs_crowdnav_with_the_crowd_settings_and_refuses_a_unicycle():
    from agents.envs import make_env
    from agents.policies.flow_field import FlowFieldPolicy
    from agents.scene import scene_of

    def reset(policy: FlowFieldPolicy, env_id: str) -> FlowFieldPolicy:
        env = make_env(env_id, "oracle")
        try:
            env.reset(seed=0)
            policy.reset(scene_of(env))
        finally:
            env.close()
        return policy

    agile = reset(FlowFieldPolicy("oracle", agile=True), "mof_env/CrowdNavCircle-v0")
    assert (agile.config.name, agile._planner.controller.config.name) == ("crowd", "full_speed")
    default = reset(FlowFieldPolicy("oracle"), "mof_env/CrowdNavCircle-v0")
    assert (default.config.name, default._planner.controller.config.name) == ("default", "default")
    with pytest.raises(ValueError, match="agile=True needs a holonomic robot"):
        reset(FlowFieldPolicy("oracle", agile=True), "mof_env/Crossing-v0")
