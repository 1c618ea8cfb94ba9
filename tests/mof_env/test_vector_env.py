"""The vector env: N worlds in one process, the same episodes as N single envs, Gymnasium's vector API."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import mof_env
from mof_env.raycasting import RayCaster, cast_batch
from mof_env.vector_env import MovingObstaclesVectorEnv

SHORT = {"time_limit": 2.0}
"""Episodes of 20 steps, so that worlds end and reset alone within a test."""


def _vector(env_id, n, **config):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **config)


def _sync(env_id, n, **config):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **config)


def _same_run(env_id, n, steps, seed=5, **config):
    """Step the vector env and Gymnasium's SyncVectorEnv of single envs alike; assert every output is equal."""
    ours, theirs = _vector(env_id, n, **config), _sync(env_id, n, **({"info": "compact"} | config))
    try:
        assert data_equivalence(ours.reset(seed=seed), theirs.reset(seed=seed), exact=True)
        ours.action_space.seed(seed)
        ended = 0
        for _ in range(steps):
            actions = ours.action_space.sample()
            a, b = ours.step(actions), theirs.step(actions)
            for mine, reference in zip(a, b):
                assert data_equivalence(mine, reference, exact=True)
            ended += int(np.sum(a[2] | a[3]))
        return ended
    finally:
        ours.close()
        theirs.close()


@pytest.mark.parametrize("env_id", sorted(mof_env.ENV_IDS))
def test_every_id_makes_a_vector_env_through_its_vector_entry_point(env_id):
    envs = _vector(env_id, 3)
    try:
        assert isinstance(envs.unwrapped, MovingObstaclesVectorEnv)
        assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        obs, info = envs.reset(seed=0)
        assert obs in envs.observation_space and obs.shape[0] == 3
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert obs in envs.observation_space
        assert reward.shape == terminated.shape == truncated.shape == (3,) and reward.dtype == np.float64
        assert set(info) >= {"time", "_time", "rewards", "is_success", "distance_to_goal"} and "truth" not in info
    finally:
        envs.close()


def test_the_vector_api_contract():
    envs = _vector("mof_env/Crossing-v0", 3)
    single = gym.make("mof_env/Crossing-v0")
    assert envs.num_envs == 3 and envs.spec.id == "mof_env/Crossing-v0"
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space == gym.vector.utils.batch_space(single.observation_space, 3)
    assert envs.action_space == gym.vector.utils.batch_space(single.action_space, 3)
    obs, _ = envs.reset(seed=1)
    kept = obs.copy()
    obs[:] = 0.0  # the caller's arrays are its own
    again, *_ = envs.step(np.zeros((3, 2), dtype=np.float32))
    assert not np.array_equal(again, obs) and np.array_equal(envs.reset(seed=1)[0], kept)
    envs.close()
    envs.close()  # closing twice is harmless


@pytest.mark.parametrize("env_id", ["mof_env/Crossing-v0", "mof_env/Navigation-v0", "mof_env/CrowdNavCircle-v0"])
def test_same_episodes_as_single_envs_bit_for_bit(env_id):
    assert _same_run(env_id, 4, 45, **SHORT) > 0  # worlds ended and reset along the way


@pytest.mark.parametrize("config", [
    {"lidar": {"rotating": True}},
    {"camera": {"enabled": True}},
    {"lidar": {"rate": 30.0}},
    {"observation": {"type": "dict"}},
    {"observation": {"type": "lidar", "lidar_downsample": 4}},
    {"info": "full"},
    {"terminate_on_collision": False},
    {"action": {"type": "discrete"}},
], ids=lambda c: str(c))
def test_same_episodes_as_single_envs_with_other_settings(config):
    _same_run("mof_env/Navigation-v0", 3, 25, **(SHORT | config))


def test_office_scenario_same_as_single_envs():
    _same_run("mof_env/Office-v0", 3, 25, **SHORT)


def test_the_full_info_on_request():
    envs = _vector("mof_env/Crossing-v0", 2, info="full")
    envs.reset(seed=0)
    *_, info = envs.step(np.zeros((2, 2), dtype=np.float32))
    assert info["truth"].shape == (2,) and info["scan"][0].ranges.shape == (360,)


def test_a_world_that_ends_resets_alone_on_the_next_step():
    envs = _vector("mof_env/Crossing-v0", 2, time_limit=2.0)
    envs.reset(seed=[10, 11])
    still = np.zeros((2, 2), dtype=np.float32)
    for _ in range(10):
        envs.step(still)
    envs.reset(options={"reset_mask": np.array([True, False])})  # world 0 starts over, world 1 goes on
    for _ in range(9):
        envs.step(still)
    _, _, terminated, truncated, info = envs.step(still)
    assert list(truncated) == [False, True] and not terminated.any() and list(info["outcome"]) == [None, "timeout"]
    obs, reward, terminated, truncated, info = envs.step(still)
    assert reward[1] == 0.0 and not terminated.any() and not truncated.any()
    assert np.allclose(info["time"], [1.1, 0.0]) and list(info["_rewards"]) == [True, True]
    single = gym.make("mof_env/Crossing-v0", time_limit=2.0)
    single.reset(seed=11)
    for _ in range(20):
        single.step(still[1])
    assert np.array_equal(obs[1], single.reset()[0])  # its generator went on, as a single env's does


def test_seeds_go_one_per_world():
    envs = _vector("mof_env/Crossing-v0", 3)
    obs, _ = envs.reset(seed=40)
    for i in range(3):
        alone, _ = gym.make("mof_env/Crossing-v0").reset(seed=40 + i)
        assert np.array_equal(obs[i], alone)
    listed, _ = envs.reset(seed=[42, 41, 40])
    assert np.array_equal(listed[::-1], obs)
    mixed, _ = envs.reset(seed=[40, None, 42])
    assert np.array_equal(mixed[0], obs[0]) and np.array_equal(mixed[2], obs[2])


@pytest.mark.parametrize("seed, error, words", [
    ([1, 2], ValueError, "one seed per world (3), got 2"),
    ([1, 2, -3], ValueError, "seed[2]"),
    (-1, ValueError, "seed"),
    ("7", TypeError, "seed must be None, an int"),
    ([1, 2, 2.5], TypeError, "seed[2]"),
])
def test_bad_seeds_are_rejected(seed, error, words):
    envs = _vector("mof_env/Crossing-v0", 3)
    with pytest.raises(error, match=words.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")):
        envs.reset(seed=seed)


def test_bad_reset_options_are_rejected():
    envs = _vector("mof_env/Crossing-v0", 2)
    with pytest.raises(ValueError, match="first reset"):
        envs.reset(options={"reset_mask": np.array([True, False])})
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="only the option 'reset_mask'"):
        envs.reset(options={"goal": (1, 2)})
    with pytest.raises(ValueError, match="bool array of shape"):
        envs.reset(options={"reset_mask": [True, False]})
    with pytest.raises(ValueError, match="at least one world"):
        envs.reset(options={"reset_mask": np.zeros(2, dtype=bool)})


def test_max_episode_steps_is_refused_for_time_limit():
    with pytest.raises(ValueError, match="set time_limit"):
        _vector("mof_env/Crossing-v0", 2, max_episode_steps=10)


@pytest.mark.parametrize("n", [0, -2])
def test_num_envs_below_one_is_rejected(n):
    with pytest.raises(ValueError, match="num_envs"):
        _vector("mof_env/Crossing-v0", n)


def test_bad_actions_are_rejected_before_any_world_moves():
    envs = _vector("mof_env/Crossing-v0", 3)
    with pytest.raises(ResetNeeded):
        envs.step(np.zeros((3, 2), dtype=np.float32))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*got \(2, 2\)"):
        envs.step(np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*got \(6,\)"):
        envs.step(np.zeros(6, dtype=np.float32))
    bad = np.zeros((3, 2), dtype=np.float32)
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"finite; worlds \[2\]"):
        envs.step(bad)
    with pytest.raises(TypeError, match="real numbers"):
        envs.step(np.full((3, 2), "a"))
    *_, info = envs.step(np.zeros((3, 2), dtype=np.float32))
    assert np.allclose(info["time"], 0.1)  # the rejected steps moved nothing


def test_render_mode_rgb_array_gives_each_worlds_frame():
    envs = _vector("mof_env/Crossing-v0", 2, render_mode="rgb_array", render_size=96)
    envs.reset(seed=0)
    assert [frame.shape for frame in envs.render()] == [(96, 96, 3)] * 2
    with pytest.raises(ValueError, match="render_mode"):
        _vector("mof_env/Crossing-v0", 2, render_mode="human")


def test_batched_cast_gives_each_caster_its_own_ranges_and_ids():
    envs = [gym.make(i).unwrapped for i in ("mof_env/Navigation-v0", "mof_env/Office-v0", "mof_env/Crossing-v0")]
    jobs = []
    for k, env in enumerate(envs):
        env.reset(seed=k)
        world = env._episode.world
        jobs.append((env._episode.lidar.caster, world.pose, world.shapes_at(world.time)))
    alone = [caster.cast(pose, shapes, with_ids=True) for caster, pose, shapes in jobs]
    cast_batch(jobs)
    batched = [caster.cast(pose, shapes, with_ids=True) for caster, pose, shapes in jobs]
    assert data_equivalence(alone, batched, exact=True)
    assert any((ids >= 0).any() for _, _, ids in batched)  # obstacles were hit: the ids were read back


def test_a_batched_cast_is_used_only_for_the_same_cast():
    env = gym.make("mof_env/Crossing-v0").unwrapped
    env.reset(seed=0)
    world = env._episode.world
    caster: RayCaster = env._episode.lidar.caster
    shapes = world.shapes_at(world.time)
    cast_batch([(caster, world.pose, shapes)])
    elsewhere = (world.pose[0] + 1.0, world.pose[1], world.pose[2])
    assert data_equivalence(caster.cast(elsewhere, shapes), RayCaster.cast(caster, elsewhere, shapes), exact=True)
    assert caster._precast is None  # spent by the call, whether used or not
