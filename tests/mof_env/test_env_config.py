"""Typed configuration of the environments: defaults, overrides and clear errors for bad input."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import mof_env
from mof_env.geometry import compose
from mof_env.config import EnvConfig


def test_defaults_and_nested_overrides():
    env = gym.make("mof_env/Navigation-v0", lidar={"n_beams": 180}, robot={"radius": 0.3}, scenario_params={"n_obstacles": 3})
    c = env.unwrapped.config
    assert c.lidar.n_beams == 180 and c.lidar.range_max == 8.0 and c.robot.radius == 0.3
    _, info = env.reset(seed=0)
    assert len(info["truth"]) == 3


def test_scenario_defaults_apply_under_user_overrides():
    env = gym.make("mof_env/CrowdNavCircle-v0", robot={"radius": 0.2})
    c = env.unwrapped.config
    assert c.control_dt == 0.25 and c.time_limit == 25.0 and c.robot.kinematics == "holonomic"
    assert c.robot.radius == 0.2  # merged into, not replacing, the scenario's robot settings


@pytest.mark.parametrize(
    "config, message",
    [
        ({"lidr": {}}, r"unknown EnvConfig field\(s\) \['lidr'\]; valid fields: \[.*'lidar'"),
        ({"robot": {"radus": 1.0}}, r"unknown RobotConfig field.*valid fields: \[.*'radius'"),
        ({"robot": {"radius": -0.1}}, r"robot.radius must lie in \(0.0, 5.0\]"),
        ({"scenario": "maze"}, r"unknown scenario 'maze'; valid scenarios"),
        ({"scenario_params": {"n_obstacle": 3}}, r"unknown NavigationParams field.*'n_obstacles'"),
        ({"control_dt": 0.1, "physics_dt": 0.03}, "whole multiple"),
        ({"lidar": {"enabled": False}, "observation": {"type": "lidar"}}, "needs the lidar"),
        ({"observation": {"lidar_downsample": 7, "type": "lidar"}}, "must divide"),
        ({"observation": {"type": "pixels"}}, "observation.type must be one of"),
        ({"lidar": {"enabled": False}}, "needs the detector and a sensor"),
        ({"detector": {"lidar_bank": "best"}}, "unknown bank preset 'best'"),
        ({"detector": {"lidar_bank": {"th_edge": 0.1}}}, "unknown BankConfig field"),
        ({"reward": {"proximity": -1.0}}, "reward.proximity"),
        ({"lidar": {"rate": 0.0}}, "lidar.rate"),
        ({"info": "minimal"}, r"info must be one of \['full', 'compact'\], got 'minimal'"),
        ({"detector": {"fusion_dt": -0.1}}, "detector.fusion_dt"),
        ({"detector": {"cloud_surface_depth": -0.1}}, "detector.cloud_surface_depth"),
        ({"detector": {"cloud_surface_depth": 0.0}}, "cloud_surface_growth needs a positive cloud_surface_depth"),
        ({"lidar": {"model": "real"}}, r"lidar.model must be one of \['clean', 'realistic'\], got 'real'"),
        ({"lidar": {"surfaces": {"persons": "denim"}}}, r"surfaces.persons must be one of \[.*'trousers'"),
        ({"lidar": {"faults": {"resolution": -0.001}}}, "faults.resolution"),
        ({"lidar": {"faults": {"no_return": "none"}}}, r"faults.no_return must be one of \['inf', 'nan', 'zero', 'max'\]"),
        ({"scenario_params": {"walkers": "robots"}}, r"scenario_params.walkers must be one of \['persons', 'discs'\]"),
    ],
)
def test_bad_configs_raise_naming_the_field(config, message):
    with pytest.raises((ValueError, TypeError), match=message):
        gym.make("mof_env/Navigation-v0", **config)


def test_the_camera_bank_reads_surface_means_unless_told_otherwise():
    from detector.pointcloud import DEPTH_CAMERA_SURFACE
    from mof_env.camera import CameraConfig
    from mof_env.perception import DetectorConfig, Perception

    camera = CameraConfig(enabled=True)
    projection = Perception(DetectorConfig(), None, camera).banks["camera"].projection
    assert {k: getattr(projection, k) for k in DEPTH_CAMERA_SURFACE} == DEPTH_CAMERA_SURFACE
    paper = DetectorConfig(camera_bank="paper_pointcloud", cloud_surface_depth=0.0, cloud_surface_growth=0.0)
    assert Perception(paper, None, camera).banks["camera"].projection.surface_depth == 0.0


def test_goal_inside_a_wall_and_too_many_obstacles_raise_on_reset():
    env = gym.make("mof_env/Navigation-v0", scenario_params={"start": (0.0, 0.0), "goal": (5.0, 0.0)})
    with pytest.raises(ValueError, match="goal .* wall"):
        env.reset(seed=0)
    env = gym.make("mof_env/Navigation-v0", scenario_params={"width": 4.0, "height": 4.0, "n_obstacles": 40, "min_goal_distance": 1.0})
    with pytest.raises(ValueError, match="cannot place 40 obstacles"):
        env.reset(seed=0)


def test_map_files_load_and_malformed_ones_raise(tmp_path):
    good = tmp_path / "map.json"
    good.write_text(json.dumps({"walls": [[[-3, -3], [3, -3]], [[3, -3], [3, 3]], [[3, 3], [-3, 3]], [[-3, 3], [-3, -3]]],
                                "polygons": [[[1, 1], [2, 1], [2, 2], [1, 2]]]}))
    env = gym.make("mof_env/Navigation-v0", scenario_params={"map_file": str(good), "n_obstacles": 2, "min_goal_distance": 1.0})
    _, info = env.reset(seed=1)
    x, y = info["robot_pose"][:2]
    assert abs(x) < 3 and abs(y) < 3 and not (1 <= x <= 2 and 1 <= y <= 2)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"polygons": [[[0, 0], [1, 1]]]}))
    with pytest.raises(ValueError, match="polygon 0"):
        gym.make("mof_env/Navigation-v0", scenario_params={"map_file": str(bad)}).reset(seed=0)


def test_config_round_trips_through_a_dict():
    c = EnvConfig.from_dict({"lidar": {"n_beams": 90}, "reward": {"success": 3.0}})
    again = EnvConfig.from_dict(c.to_dict())
    assert again == c and again.substeps == 2 and again.max_steps == math.ceil(30.0 / 0.1)
    realistic = EnvConfig.from_dict(
        {"lidar": {"model": "realistic", "faults": {"no_return": "nan"}, "surfaces": {"persons": "dark_fabric"}}}
    )
    assert realistic.lidar.faults.no_return == "nan" and realistic.lidar.surfaces.persons == "dark_fabric"
    assert EnvConfig.from_dict(realistic.to_dict()) == realistic


def test_the_general_scenarios_default_to_the_realistic_lidar_and_the_paper_cases_to_the_clean_one():
    for env_id, model in (("mof_env/Office-v0", "realistic"), ("mof_env/Crossing-v0", "realistic"),
                          ("mof_env/Navigation-v0", "realistic"), ("mof_env/PaperToward-v0", "clean"),
                          ("mof_env/CrowdNavCircle-v0", "clean")):
        assert gym.make(env_id).unwrapped.config.lidar.model == model
    assert gym.make("mof_env/Office-v0", lidar={"model": "clean"}).unwrapped.config.lidar.model == "clean"


def test_the_general_scenarios_default_to_drifting_odometry_and_the_comparisons_to_none():
    from mof_env.odometry import OdometryConfig

    for env_id, odometry in (("mof_env/Office-v0", OdometryConfig.realistic()),
                             ("mof_env/Crossing-v0", OdometryConfig.realistic()),
                             ("mof_env/Navigation-v0", OdometryConfig.realistic()),
                             ("mof_env/PaperToward-v0", OdometryConfig()),
                             ("mof_env/CrowdNavCircle-v0", OdometryConfig())):
        assert gym.make(env_id).unwrapped.config.odometry == odometry
    env = gym.make("mof_env/Crossing-v0", terminate_on_collision=False)
    _, info = env.reset(seed=3)
    start = info["robot_pose"]
    for _ in range(100):
        _, _, _, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
    odom_in_map = compose(start, info["robot_pose_odom"])
    assert 1e-3 < math.dist(odom_in_map[:2], info["robot_pose"][:2]) < 0.5  # odom has drifted off the map pose
    assert gym.make("mof_env/Crossing-v0", odometry=OdometryConfig()).unwrapped.config.odometry == OdometryConfig()


def test_scenarios_listed_match_the_registry():
    used = {kwargs["scenario"] for kwargs in mof_env.ENV_IDS.values()}
    assert used == set(mof_env.SCENARIOS)
    assert np.all([i.endswith("-v0") for i in mof_env.ENV_IDS])
