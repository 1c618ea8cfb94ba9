"""Environments by id and perception, and the observation a learned agent brings with it."""

from __future__ import annotations

import json

import pytest

import numpy as np

from agents.envs import env_kwargs, make_batch, make_env, observation_through
from agents.policies.learned import SHIPPED_MODELS
from agents.policies.registry import policy_env_config


def test_objects_are_read_through_the_perception():
    assert observation_through("detector") == {"type": "detected"}
    assert observation_through("oracle", {"type": "detected", "max_objects": 4}) == {"type": "oracle", "max_objects": 4}
    mixed = {"type": "dict", "dict_keys": ["detected", "lidar"], "lidar_downsample": 10}
    assert observation_through("oracle", mixed)["dict_keys"] == ["oracle", "lidar"]
    assert observation_through("detector", {"type": "dict"})["dict_keys"] == ["detected", "lidar"]
    assert observation_through("oracle", {"type": "lidar"}) == {"type": "lidar"}
    with pytest.raises(ValueError, match="perception"):
        observation_through("truth")


def test_the_oracle_runs_without_the_detector_and_keeps_other_settings():
    kwargs = env_kwargs("oracle", {"time_limit": 5.0, "observation": {"type": "dict", "dict_keys": ["detected"]}})
    assert kwargs == {"time_limit": 5.0, "observation": {"type": "dict", "dict_keys": ["oracle"]},
                      "detector": {"enabled": False}}
    env = make_env("mof_env/Crossing-v0", "oracle", {"observation": {"type": "dict", "dict_keys": ["detected", "lidar"]}})
    assert sorted(env.observation_space.spaces) == ["goal", "lidar", "oracle", "velocity"]


def test_a_batch_of_worlds_is_made_as_single_envs_are():
    batch = make_batch("mof_env/Crossing-v0", "oracle", 2, {"time_limit": 5.0})
    single = make_env("mof_env/Crossing-v0", "oracle", {"time_limit": 5.0})
    assert batch.single_observation_space == single.observation_space and batch.num_envs == 2
    assert batch.config.detector.enabled is False and batch.config.info == "compact"
    obs, _ = batch.reset(seed=3)
    assert np.array_equal(obs[1], single.reset(seed=4)[0])
    assert make_batch("mof_env/Crossing-v0", "oracle", 1, {"info": "full"}).config.info == "full"
    with pytest.raises(ValueError, match="num_envs"):
        make_batch("mof_env/Crossing-v0", "oracle", 0)


def test_a_learned_agent_brings_the_observation_it_was_trained_on(tmp_path):
    assert policy_env_config("flowfield") == {}
    model = tmp_path / "agent.zip"
    model.write_bytes(b"")
    observation = {"type": "dict", "dict_keys": ["detected", "lidar"], "lidar_downsample": 10}
    config = {"train_config": {"algo": "ppo", "env_config": {"observation": observation, "time_limit": 9.0}}}
    (tmp_path / "agent.json").write_text(json.dumps(config))
    assert policy_env_config("ppo", "crossing", model) == {"observation": observation}
    for scenario, shipped in SHIPPED_MODELS.items():
        trained = json.loads(shipped.with_suffix(".json").read_text())["train_config"]
        assert policy_env_config("ppo", scenario) == (
            {"observation": trained["env_config"]["observation"]} if "observation" in trained["env_config"] else {}
        )


def test_the_scene_is_the_episodes_layout():
    from gymnasium.error import ResetNeeded

    from agents.scene import scene_of

    env = make_env("mof_env/Office-v0", "oracle")
    with pytest.raises(ResetNeeded):
        scene_of(env)
    env.reset(seed=2)
    scene, layout = scene_of(env), env.unwrapped.layout
    assert scene.start_pose == tuple(float(v) for v in layout.robot_pose)
    assert scene.goal == (float(layout.goal[0]), float(layout.goal[1]))
    assert scene.static_map is layout.static_map and scene.robot == env.unwrapped.config.robot
