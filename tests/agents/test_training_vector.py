"""Training on batched worlds: the SB3 VecEnvs over the vector env, in one process and in worker processes."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

from agents.cli import main
from agents.envs import make_env
from agents.training.runs import TrainConfig, _train_batch, batched, make_vec_env
from agents.training.vector import BatchVecEnv, WorkerBatches

SHORT = {"time_limit": 1.5}
TINY_PPO = {"n_steps": 32, "batch_size": 32, "n_epochs": 1}


def _same(a, b) -> bool:
    """Equal values, be they arrays, mappings, sequences or scalars (numpy scalars equal to Python ones)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (np.ndarray, np.generic)) or isinstance(b, (np.ndarray, np.generic)):
        return np.array_equal(a, b)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _single_envs(config: TrainConfig, n: int) -> VecEnv:
    factory = functools.partial(make_env, config.env_id, config.perception, {"info": "compact"} | SHORT)
    return DummyVecEnv([factory] * n)


def test_batched_worlds_play_the_episodes_of_single_envs_with_their_infos():
    config = TrainConfig(env_id="mof_env/Crossing-v0", env_config=SHORT)
    ours, theirs = BatchVecEnv(_train_batch(config, 3)), _single_envs(config, 3)
    ours.seed(7)
    theirs.seed(7)
    assert np.array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(40):
        actions = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        ours.step_async(actions)
        theirs.step_async(actions)
        a, b = ours.step_wait(), theirs.step_wait()
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[1].dtype == b[1].dtype == np.float32
        assert np.array_equal(a[2], b[2]) and _same(a[3], b[3])
        ended += int(a[2].sum())
    assert ended >= 3  # every world ended and started over within the run
    assert all("terminal_observation" in info for info, done in zip(a[3], a[2]) if done)


def test_workers_play_the_same_episodes_as_one_batch():
    config = TrainConfig(env_id="mof_env/Crossing-v0", perception="oracle", env_config=SHORT, n_envs=5, workers=2)
    one = BatchVecEnv(_train_batch(config, 5))
    spread = WorkerBatches(functools.partial(_train_batch, config), 5, 2)
    try:
        assert spread.starts == [0, 3, 5]
        one.seed(3)
        spread.seed(3)
        assert np.array_equal(one.reset(), spread.reset())
        rng = np.random.default_rng(2)
        for _ in range(20):
            actions = rng.uniform(-1, 1, (5, 2)).astype(np.float32)
            a, b = one.step(actions), spread.step(actions)
            assert all(np.array_equal(x, y) for x, y in zip(a[:3], b[:3])) and _same(a[3], b[3])
        assert spread.get_attr("render_mode") == [None] * 5
        assert spread.get_attr("np_random", [4])[0].bit_generator.state == one.get_attr("np_random", [4])[0].bit_generator.state
        assert spread.env_method("close", indices=[1, 3]) == [None, None]
        assert spread.env_is_wrapped(DummyVecEnv) == [False] * 5
        with pytest.raises(ValueError, match=r"one row per world \(5\), got shape \(3, 2\)"):
            spread.step(np.zeros((3, 2), dtype=np.float32))
        bad = np.zeros((5, 2), dtype=np.float32)
        bad[4, 0] = np.nan
        with pytest.raises(ValueError, match=r"actions must be finite; worlds \[4\]"):
            spread.step(bad)
        with pytest.raises(ValueError, match=r"a continuous action must have 2 values"):  # raised in a worker, here again
            spread.env_method("_command", 7, indices=[4])
        assert spread.step(np.zeros((5, 2), dtype=np.float32))[0].shape == (5, 52)  # the workers go on
    finally:
        spread.close()
        one.close()


def test_make_vec_env_batches_plain_agents_and_not_residual_ones():
    plain = TrainConfig(n_envs=2, env_config=SHORT)
    assert batched(plain) and not batched(plain.replace(vector_env=False)) and not batched(plain.replace(residual=0.3))
    vec = make_vec_env(plain)
    try:
        assert isinstance(vec, VecMonitor) and isinstance(vec.venv, BatchVecEnv)
        obs = vec.reset()
        obs2, rewards, dones, infos = vec.step(np.zeros((2, 2), dtype=np.float32))
        assert obs.shape == obs2.shape == (2, 52) and "rewards" in infos[0] and "truth" not in infos[0]
    finally:
        vec.close()


@pytest.mark.parametrize("changes, words", [
    ({"workers": 3, "n_envs": 2}, "workers must lie in"),
    ({"workers": 0}, "workers must lie in"),
    ({"workers": 2, "vector_env": False}, "need vector_env True"),
    ({"workers": 2, "residual": 0.3}, "need vector_env True and no residual"),
    ({"vector_env": "yes"}, "vector_env"),
])
def test_bad_workers_settings_are_rejected(changes, words):
    with pytest.raises((ValueError, TypeError), match=words):
        TrainConfig.from_dict({"n_envs": 2} | changes)


def test_mof_train_steps_batches_in_worker_processes(tmp_path, capsys):
    status = main(["train", "--out", str(tmp_path), "--timesteps", "128", "--n-envs", "4", "--workers", "2",
                   "--eval-freq", "64", "--eval-episodes", "1", "--checkpoint-freq", "0", "--no-progress",
                   "--perception", "oracle", "--hyperparams", json.dumps(TINY_PPO),
                   "--env-config", json.dumps(SHORT)])
    assert status == 0
    assert "128 steps (128 asked) in" in capsys.readouterr().out
    saved = json.loads((tmp_path / "config.json").read_text())["train_config"]
    assert saved["n_envs"] == 4 and saved["workers"] == 2 and saved["vector_env"] is True
    assert (tmp_path / "model.zip").is_file() and (tmp_path / "best" / "best_model.zip").is_file()


def test_mof_train_single_envs_keeps_the_old_path(tmp_path, capsys):
    status = main(["train", "--out", str(tmp_path), "--timesteps", "64", "--n-envs", "2", "--single-envs",
                   "--eval-freq", "0", "--checkpoint-freq", "0", "--no-progress", "--perception", "oracle",
                   "--hyperparams", json.dumps(TINY_PPO), "--env-config", json.dumps(SHORT)])
    assert status == 0
    assert json.loads((tmp_path / "config.json").read_text())["train_config"]["vector_env"] is False


def test_mof_train_rejects_more_workers_than_worlds(tmp_path, capsys):
    status = main(["train", "--out", str(tmp_path / "run"), "--n-envs", "2", "--workers", "3"])
    assert status != 0 and "workers must lie in" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
