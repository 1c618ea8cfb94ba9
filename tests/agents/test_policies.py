"""Policies behind one interface: each drives an episode; the helpers turn velocities into actions correctly."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from agents.policies.baselines import PotentialFieldConfig, goal_velocity, repulsion
from agents.envs import make_env
from agents.episodes import run_episode
from agents.policies.registry import POLICY_NAMES, make_policy
from agents.policies.interface import (
    DEFAULT_OBJECT_RADIUS, Policy, check_continuous, holonomic_action, objects_of, robot_state, unicycle_action,
    velocity_action,
)
from mof_env import RobotConfig

EMPTY_ROOM = {"scenario_params": {"n_obstacles": 0, "start": (-3.0, 0.5), "goal": (3.0, -0.5)}}
PLANNERS = [name for name in POLICY_NAMES if name != "ppo"]


@pytest.fixture(scope="module")
def room_env():
    env = make_env("mof_env/Navigation-v0", "oracle", EMPTY_ROOM)
    yield env
    env.close()


@pytest.fixture(scope="module")
def holonomic_room_env():
    env = make_env("mof_env/Navigation-v0", "oracle", EMPTY_ROOM | {"robot": {"kinematics": "holonomic"}})
    yield env
    env.close()


@pytest.mark.parametrize("kinematics", ["unicycle", "holonomic"])
@pytest.mark.parametrize("name", PLANNERS)
def test_every_planner_reaches_the_goal_of_an_empty_room(room_env, holonomic_room_env, name, kinematics):
    env = room_env if kinematics == "unicycle" else holonomic_room_env
    record = run_episode(env, make_policy(name, "oracle"), seed=3)
    assert record.outcome == "success"
    # 6.08 m straight, less the 0.3 m goal tolerance; a detour of more than 50 % would mean the policy wanders
    assert 5.7 < record.path_length < 9.2
    assert record.min_clearance == math.inf and record.discomfort_steps == 0


@pytest.mark.parametrize("name", ["flowfield", "orca", "apf"])
def test_planners_run_on_detections_among_moving_obstacles(name):
    env = make_env("mof_env/Crossing-v0", "detector", {"time_limit": 4.0})
    record = run_episode(env, make_policy(name, "detector"), seed=1_000_000)
    assert record.outcome in ("success", "collision", "timeout")
    assert record.steps <= 40 and record.path_length > 0.2  # it moved toward the goal in 4 s
    assert record.min_clearance < math.inf


def test_a_policy_is_anything_with_predict_and_reset(room_env):
    class Stand(Policy):
        name = "stand"

        def predict(self, observation, info):
            return np.zeros(2, dtype=np.float32)

    with pytest.raises(TypeError):
        Policy()  # type: ignore[abstract]
    env = make_env("mof_env/Navigation-v0", "oracle", EMPTY_ROOM | {"time_limit": 1.0})
    record = run_episode(env, Stand(), seed=0)
    assert record.outcome == "timeout" and record.steps == 10 and record.path_length == pytest.approx(0.0, abs=1e-9)


def test_discrete_action_spaces_are_refused():
    env = make_env("mof_env/Navigation-v0", "oracle", EMPTY_ROOM | {"action": {"type": "discrete"}})
    with pytest.raises(ValueError, match="continuous"):
        check_continuous(env.action_space)


def test_unknown_policy_and_perception_are_named():
    with pytest.raises(ValueError, match="policy must be one of"):
        make_policy("sarl")
    with pytest.raises(ValueError, match="perception must be one of"):
        make_policy("orca", "lidar")


UNICYCLE = RobotConfig(max_speed=1.0, max_angular_speed=2.0)
HOLONOMIC = RobotConfig(kinematics="holonomic", max_speed=0.5)


def test_unicycle_action_normalises_and_clips():
    assert unicycle_action(0.5, -1.0, UNICYCLE).tolist() == [0.5, -0.5]
    assert unicycle_action(3.0, 10.0, UNICYCLE).tolist() == [1.0, 1.0]
    np.testing.assert_allclose(unicycle_action(-0.3, 0.0, UNICYCLE), [-0.6, 0.0])  # backs at up to 0.5 m/s
    no_reverse = RobotConfig(max_speed=1.0, max_angular_speed=2.0, max_reverse_speed=0.0)
    assert unicycle_action(-0.3, 0.0, no_reverse).tolist() == [0.0, 0.0]  # this robot cannot reverse


def test_holonomic_action_is_the_map_velocity_in_the_robot_frame():
    # robot facing +y: a map velocity along +y is straight ahead, along +x is to its right
    assert np.allclose(holonomic_action(np.array([0.0, 0.25]), math.pi / 2, HOLONOMIC), [0.5, 0.0], atol=1e-7)
    assert np.allclose(holonomic_action(np.array([0.25, 0.0]), math.pi / 2, HOLONOMIC), [0.0, -0.5], atol=1e-7)
    assert np.linalg.norm(holonomic_action(np.array([3.0, 4.0]), 0.0, HOLONOMIC)) == pytest.approx(1.0)


def test_velocity_action_turns_on_the_spot_when_the_velocity_is_behind():
    behind = velocity_action(np.array([-1.0, 0.1]), 0.0, UNICYCLE)
    assert behind[0] == 0.0 and behind[1] == 1.0  # full left turn toward +179 deg
    ahead = velocity_action(np.array([0.8, 0.0]), 0.0, UNICYCLE)
    assert ahead.tolist() == pytest.approx([0.8, 0.0])


def test_goal_velocity_slows_linearly_near_the_goal():
    far = goal_velocity(np.zeros(2), np.array([3.0, 4.0]), 1.0, 0.5)
    assert far.tolist() == pytest.approx([0.6, 0.8])
    near = goal_velocity(np.zeros(2), np.array([0.0, 0.25]), 1.0, 0.5)
    assert near.tolist() == pytest.approx([0.0, 0.5])


def test_repulsion_follows_the_classic_gradient():
    cfg = PotentialFieldConfig(repulsion=0.5, influence=1.0)
    force = repulsion(np.array([[2.0, 0.0], [0.0, -5.0]]), np.array([0.5, 1.5]), cfg)
    # only the first source is within reach: 0.5 (1/0.5 - 1) / 0.25 = 2, along +x
    assert force.tolist() == pytest.approx([2.0, 0.0])


def test_objects_come_from_detections_or_from_the_truth():
    detections = SimpleNamespace(positions=np.array([[1.0, 2.0]]), velocities=np.array([[0.5, 0.0]]),
                                 seen_width=np.array([1.0]))
    truth = SimpleNamespace(positions=np.array([[4.0, 4.0], [5.0, 5.0]]), velocities=np.zeros((2, 2)),
                            radii=np.array([0.3, 0.4]))
    info = {"detections": detections, "truth": truth}
    seen = objects_of(info, "detector")
    assert len(seen) == 1 and seen.radii.tolist() == [0.5]
    detections.seen_width = np.array([0.2])
    assert objects_of(info, "detector").radii.tolist() == [DEFAULT_OBJECT_RADIUS]
    assert objects_of(info, "oracle").radii.tolist() == [0.3, 0.4]


def test_robot_state_turns_the_own_frame_velocity_into_map():
    info = {"robot_pose": (1.0, 2.0, math.pi / 2), "robot_velocity": np.array([0.5, 0.3])}
    _, unicycle = robot_state(info, UNICYCLE)
    assert unicycle.tolist() == pytest.approx([0.0, 0.5])
    _, holonomic = robot_state(info, HOLONOMIC)
    assert holonomic.tolist() == pytest.approx([-0.3, 0.5])
