"""Why episodes end and the social measures, on episodes whose ending is known and on hand-made trajectories."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.cli import main
from agents.envs import make_env
from agents.episodes import (HIT_SPEED, STUCK_DISTANCE, classify, is_stuck, mean_jerk, path_irregularity,
                             reacts_to_robot, run_episode)
from agents.policies.interface import Policy, holonomic_action, robot_state, velocity_action
from agents.policies.registry import make_policy
from mof_env import Collision
from mof_env.office import OfficePeople, OfficePeopleParams

EMPTY_ROOM = {"scenario_params": {"n_obstacles": 0, "start": (-3.0, 0.5), "goal": (3.0, -0.5)}}
ONE_LANE = {"scenario_params": {"n_lanes": 1, "per_lane": 1, "speed": 1.0, "box_fraction": 0.0}}
"""One obstacle crossing the robot's way along y = 0 at 1 m/s, eastward, reappearing in the west."""


class Fixed(Policy):
    """The same action every step."""

    def __init__(self, action: tuple[float, float]) -> None:
        self.action = np.array(action, dtype=np.float32)

    def predict(self, observation, info):
        return self.action


class StandInTheLane(Policy):
    """Waits until the obstacle has passed, drives into its lane and stops there."""

    def predict(self, observation, info):
        (x, y, _), _ = robot_state(info, self.scene.robot)
        passed = info["truth"].positions[0, 0] > x + 1.5
        self.entering = getattr(self, "entering", False) or passed
        return np.array([1.0 if self.entering and y < -0.3 else 0.0, 0.0], dtype=np.float32)


class Chase(Policy):
    """A holonomic robot driving at full speed at where the obstacle will be in a second."""

    def predict(self, observation, info):
        (x, y, yaw), _ = robot_state(info, self.scene.robot)
        truth = info["truth"]
        aim = truth.positions[0] + truth.velocities[0] - np.array([x, y])
        return holonomic_action(aim / np.hypot(*aim) * self.scene.robot.max_speed, yaw, self.scene.robot)


class AwayFromGoal(Policy):
    """Drives away from the goal at full speed."""

    def predict(self, observation, info):
        (x, y, yaw), _ = robot_state(info, self.scene.robot)
        away = np.array([x, y]) - np.array(self.scene.goal)
        return velocity_action(away / np.hypot(*away) * self.scene.robot.max_speed, yaw, self.scene.robot)


def _run(env_id: str, policy: Policy, config: dict, seed: int = 0):
    env = make_env(env_id, "oracle", config)
    try:
        return run_episode(env, policy, seed)
    finally:
        env.close()


# ------------------------------------------------------------------ known episodes
def test_standing_in_the_path_of_a_blind_obstacle_is_hit_still():
    record = _run("mof_env/Crossing-v0", StandInTheLane(), ONE_LANE, seed=4)
    assert record.outcome == "collision" and record.collided_with == "obstacle"
    assert record.failure_class == "hit_still" and record.contact_speed_m_per_s <= HIT_SPEED
    assert not record.obstacle_reacts  # scripted traffic keeps to its lane
    # the obstacle came into the robot's personal space once, and stayed until it touched
    assert record.personal_space_entries == 1 and 0 < record.personal_space_share < 0.5


def test_driving_into_an_obstacle_is_hit_moving():
    record = _run("mof_env/Crossing-v0", Chase(), ONE_LANE | {"robot": {"kinematics": "holonomic"}}, seed=0)
    assert record.outcome == "collision" and record.collided_with == "obstacle"
    assert record.failure_class == "hit_moving" and record.contact_speed_m_per_s > 0.5


def test_driving_into_a_wall_is_wall():
    record = _run("mof_env/Navigation-v0", AwayFromGoal(), EMPTY_ROOM, seed=1)
    assert record.outcome == "collision" and record.collided_with == "wall"
    assert record.failure_class == "wall" and record.contact_speed_m_per_s > 0.5
    assert not record.obstacle_reacts


def test_spinning_in_place_until_the_time_limit_is_stuck():
    record = _run("mof_env/Navigation-v0", Fixed((0.0, 1.0)), EMPTY_ROOM | {"time_limit": 8.0})
    assert record.outcome == "timeout" and record.failure_class == "stuck"
    assert math.isnan(record.contact_speed_m_per_s)
    assert math.isnan(record.path_irregularity_rad_per_m)  # no path to turn along


def test_circling_until_the_time_limit_is_a_plain_timeout():
    # v = 0.5 m/s, w = 1 rad/s: a circle of 0.5 m radius, about 1 m across in the last 5 s
    record = _run("mof_env/Navigation-v0", Fixed((0.5, 0.5)), EMPTY_ROOM | {"time_limit": 8.0})
    assert record.outcome == "timeout" and record.failure_class == "timeout"
    # a circle turns 2 rad per metre (1 / radius); the straight line needs at most pi in all
    assert record.path_irregularity_rad_per_m > 1.0


def test_straight_to_the_goal_of_an_empty_room_is_success_without_intrusions_or_irregularity():
    room = EMPTY_ROOM | {"robot": {"kinematics": "holonomic"}}
    record = _run("mof_env/Navigation-v0", make_policy("straight", "oracle"), room, seed=3)
    assert record.outcome == "success" and record.failure_class == "success"
    assert record.personal_space_entries == 0 and record.personal_space_share == 0.0
    assert record.path_irregularity_rad_per_m == pytest.approx(0.0, abs=1e-6)  # rounding in the physics
    assert math.isnan(record.contact_speed_m_per_s) and record.collided_with == ""
    # it sets off at 2 m/s^2 and keeps 1 m/s: the jerk is only in the two changes of acceleration
    assert 0 < record.jerk_m_per_s3 < 2.0


def test_crowd_members_react_to_the_robot_only_when_not_blind():
    for blind in (True, False):
        env = make_env("mof_env/CrowdNavCircle-v0", "oracle", {"scenario_params": {"blind_to_robot": blind}})
        env.reset(seed=0)
        layout = env.unwrapped.layout
        assert [reacts_to_robot(layout, i) for i in range(len(layout.crowd))] == [not blind] * len(layout.crowd)
        env.close()
    env = make_env("mof_env/Crossing-v0", "oracle", ONE_LANE)
    env.reset(seed=0)
    assert not reacts_to_robot(env.unwrapped.layout, 0)
    env.close()


def test_in_the_reacting_office_only_attentive_people_react_to_the_robot():
    layout = OfficePeople().layout(OfficePeopleParams(n_walkers=6, n_groups=0, inattentive_share=0.5),
                                   np.random.default_rng(4), 0.25, 61.0)
    reacting = [reacts_to_robot(layout, i) for i in range(len(layout.crowd))]
    assert reacting == list(layout.crowd.attentive) and sum(reacting) == 3


# ------------------------------------------------------------------ classification
def test_classify_by_outcome_contact_and_speed():
    hit, wall = Collision(1.0, "obstacle", 2), Collision(1.0, "wall", 0)
    assert classify("success", None, math.nan, False) == "success"
    assert classify("collision", hit, 0.8, False) == "hit_moving"
    assert classify("collision", hit, HIT_SPEED, False) == "hit_still"
    assert classify("collision", wall, 0.0, False) == "wall"
    assert classify("timeout", None, math.nan, True) == "stuck"
    assert classify("timeout", None, math.nan, False) == "timeout"
    with pytest.raises(ValueError, match="needs the collision"):
        classify("collision", None, 0.0, False)


def test_stuck_reads_only_the_last_five_seconds():
    t = np.arange(0.0, 20.01, 0.1)
    still_at_the_end = np.column_stack([np.minimum(t, 10.0), np.zeros_like(t)])  # 10 m, then 10 s still
    assert is_stuck(t, still_at_the_end)
    slow = np.column_stack([0.1 * t, np.zeros_like(t)])  # 0.5 m in the last 5 s
    assert not is_stuck(t, slow)
    dithering = np.column_stack([0.1 * np.sin(5 * t), np.zeros_like(t)])
    assert is_stuck(t, dithering)
    # 5 m away until 14.9 s, then at the edge of the window: 0.29 m from the end is stuck, 0.31 m is not
    t = np.linspace(0.0, 20.0, 201)
    for distance, stuck in ((STUCK_DISTANCE - 0.01, True), (STUCK_DISTANCE + 0.01, False)):
        track = np.zeros((t.size, 2))
        track[:150, 0], track[150, 0] = 5.0, distance
        assert is_stuck(t, track) is stuck


# ------------------------------------------------------------------ metrics on hand-made trajectories
ZIGZAG = np.array([(0.0, 0.0), (1.0, 1.0), (2.0, 0.0), (3.0, 1.0), (4.0, 0.0)])


def test_path_irregularity_of_a_zigzag():
    length = 4 * math.sqrt(2)
    # holonomic: three turns of pi/2 between the legs at +-45 deg, none needed
    assert path_irregularity(ZIGZAG, (4.0, 0.0)) == pytest.approx(3 * (math.pi / 2) / length)
    # a unicycle facing the goal first turns pi/4 onto the first leg; the straight line needed no turn
    assert path_irregularity(ZIGZAG, (4.0, 0.0), initial_heading=0.0) == pytest.approx(7 * math.pi / 4 / length)


def test_path_irregularity_counts_only_turning_beyond_the_straight_line():
    straight = np.column_stack([np.linspace(0.0, 5.0, 51), np.zeros(51)])
    # a unicycle facing north must turn pi/2 toward a goal east of it: that turn is needed
    assert path_irregularity(straight, (5.0, 0.0), initial_heading=math.pi / 2) == pytest.approx(0.0, abs=1e-12)
    jitter = np.vstack([[(0.0, 0.0), (0.01, 0.005), (-0.005, 0.01)], straight[1:]])  # contact jitter below 5 cm
    assert path_irregularity(jitter, (5.0, 0.0)) == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(path_irregularity([(0.0, 0.0), (0.01, 0.0)], (5.0, 0.0)))


def test_jerk_of_constant_acceleration_is_zero_and_of_a_step_is_worked_out():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.35])  # the last step cut short, as by a collision
    velocity = np.column_stack([2.0 * t, -1.0 * t])
    assert mean_jerk(t, velocity) == pytest.approx(0.0, abs=1e-9)
    # v = (0, 1, 1) at 0.5 s: accelerations 2 then 0 m/s^2, half a second apart: |jerk| 4 m/s^3
    assert mean_jerk([0.0, 0.5, 1.0], [(0.0, 0.0), (1.0, 0.0), (1.0, 0.0)]) == pytest.approx(4.0)
    # v = t^2: the jerk is 2 m/s^3 throughout
    t = np.linspace(0.0, 2.0, 21)
    assert mean_jerk(t, np.column_stack([t**2, np.zeros_like(t)])) == pytest.approx(2.0)
    assert math.isnan(mean_jerk([0.0, 0.1], [(0.0, 0.0), (1.0, 0.0)]))


def test_metrics_reject_malformed_trajectories():
    with pytest.raises(ValueError, match="positions must be finite rows of 2"):
        path_irregularity([0.0, 1.0, 2.0], (1.0, 0.0))
    with pytest.raises(ValueError, match="times must be 3 finite, increasing"):
        mean_jerk([0.0, 0.2, 0.1], [(0.0, 0.0)] * 3)
    with pytest.raises(ValueError, match="velocities must be finite"):
        mean_jerk([0.0, 0.1, 0.2], [(0.0, math.nan)] * 3)


# ------------------------------------------------------------------ mof eval
def test_mof_eval_prints_each_episode_s_failure_class_and_the_social_measures(capsys, tmp_path):
    assert main(["eval", "--policy", "straight", "--scenario", "crossing", "--perception", "oracle",
                 "--episodes", "2", "--seed-offset", "1", "--out", str(tmp_path / "eval.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    # the straight line crosses cleanly on the second test episode and meets traffic on the third
    assert out[0].startswith("seed 1000001: success after ")
    assert out[1].startswith("seed 1000002: hit_moving (collision at 1.00 m/s) after ")
    assert all("personal space" in line and "rad/m" in line and "m/s^3" in line for line in out[:2])
    assert out[2].endswith("| failures: hit moving/hit still/wall/stuck/timeout |")
    assert out[4].endswith("| 0.50/0.00/0.00/0.00/0.00 |")
    # strict JSON: the success's undefined contact speed is null, not NaN
    def refuse(constant):
        raise ValueError(f"{constant} in strict JSON")

    saved = json.loads((tmp_path / "eval.json").read_text(), parse_constant=refuse)
    assert [e["failure_class"] for e in saved["episodes"]] == ["success", "hit_moving"]
    assert saved["episodes"][0]["contact_speed_m_per_s"] is None
    assert saved["summary"][0]["hit_still_of_failures"]["value"] == 0.0
