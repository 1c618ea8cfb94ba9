"""Short training runs that save, reload and act; the training config; ``mof train`` and ``mof eval``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.cli import main
from agents.envs import make_env
from agents.episodes import run_episode
from agents.policies.learned import SHIPPED_MODELS, StableBaselinesPolicy, model_algo
from agents.training.runs import FixedSeeds, TrainConfig, build_model, make_vec_env, train

SHORT_EPISODES = {"time_limit": 2.0}
TINY_PPO = {"n_steps": 128, "batch_size": 64, "n_epochs": 2}


def test_config_rejects_unknown_keys_and_bad_values():
    with pytest.raises(ValueError, match="unknown TrainConfig field"):
        TrainConfig.from_dict({"algorithm": "ppo"})
    with pytest.raises(ValueError, match="algo must be one of"):
        TrainConfig(algo="dqn")
    with pytest.raises(ValueError, match="n_envs must lie in"):
        TrainConfig(n_envs=0)


def test_bad_hyperparams_are_reported_as_such_before_anything_is_written(tmp_path):
    config = TrainConfig(total_timesteps=64, n_envs=1, eval_freq=0, checkpoint_freq=0, progress_bar=False,
                         hyperparams={"n_step": 64}, env_config=SHORT_EPISODES)
    with pytest.raises(ValueError, match=r"unknown PPO hyperparameter\(s\) \['n_step'\] \(did you mean 'n_steps'"):
        train(config, tmp_path / "unknown")
    with pytest.raises(ValueError, match="bad hyperparams for PPO"):
        train(config.replace(hyperparams={"batch_size": "big"}), tmp_path / "bad_value")
    assert list(tmp_path.iterdir()) == []


def test_a_models_initial_weights_do_not_depend_on_the_threads_torch_had_before():
    torch = pytest.importorskip("torch")
    config = TrainConfig(n_envs=1, perception="oracle", eval_freq=0, checkpoint_freq=0, progress_bar=False,
                         hyperparams=TINY_PPO)
    weights = []
    for threads in (1, 4):
        torch.set_num_threads(threads)
        vec_env = make_vec_env(config)
        try:
            weights.append([p.detach().clone() for p in build_model(config, vec_env, None).policy.parameters()])
        finally:
            vec_env.close()
        assert torch.get_num_threads() == config.torch_threads
    assert all(torch.equal(a, b) for a, b in zip(*weights))


def test_fixed_seeds_repeat_the_same_episodes():
    env = FixedSeeds(make_env("mof_env/Crossing-v0", "oracle"), [5, 6])
    first = [env.reset(seed=123)[0] for _ in range(3)]
    assert np.array_equal(first[0], first[2]) and not np.array_equal(first[0], first[1])


def test_plain_agents_train_on_the_compact_info_and_residual_ones_on_the_full():
    for residual, heavy in ((0.0, False), (0.3, True)):
        vec = make_vec_env(TrainConfig(n_envs=1, residual=residual, env_config=SHORT_EPISODES))
        try:
            vec.reset()
            _, _, _, infos = vec.step(np.zeros((1, 2), dtype=np.float32))
        finally:
            vec.close()
        assert "rewards" in infos[0] and ("truth" in infos[0]) is heavy


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    config = TrainConfig(total_timesteps=256, n_envs=1, eval_freq=128, eval_episodes=1, checkpoint_freq=128,
                         progress_bar=False, hyperparams=TINY_PPO, env_config=SHORT_EPISODES)
    return config, out, train(config, out)


def test_ppo_trains_saves_its_exact_config_and_reloads(ppo_run):
    config, out, result = ppo_run
    assert result.timesteps == result.asked == 256 and result.steps_per_second > 0
    saved = json.loads(result.config_path.read_text())
    assert TrainConfig.from_dict(saved["train_config"]) == config
    assert "stable_baselines3" in saved["versions"]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["ppo_128_steps.zip", "ppo_256_steps.zip"]
    assert (out / "best" / "best_model.zip").is_file() and (out / "eval" / "evaluations.npz").is_file()
    assert model_algo(result.model_path) == "ppo"
    policy = StableBaselinesPolicy(result.model_path)
    env = make_env(config.env_id, config.perception, config.env_config)
    record = run_episode(env, policy, seed=1_000_000)
    assert record.steps <= 20
    obs, info = env.reset(seed=1_000_000)
    again = StableBaselinesPolicy(result.model_path)
    assert np.array_equal(policy.predict(obs, info), again.predict(obs, info))  # deterministic


def test_sac_trains_and_acts(tmp_path):
    config = TrainConfig(algo="sac", total_timesteps=96, n_envs=1, eval_freq=0, checkpoint_freq=0,
                         progress_bar=False, env_config=SHORT_EPISODES,
                         hyperparams={"learning_starts": 32, "batch_size": 16, "buffer_size": 1000})
    result = train(config, tmp_path)
    assert result.timesteps == result.asked == 96  # SAC collects one step per env at a time: no rounding
    policy = StableBaselinesPolicy(result.model_path)
    assert policy.algo == "sac"
    env = make_env(config.env_id, config.perception, config.env_config)
    obs, info = env.reset(seed=0)
    assert env.action_space.contains(policy.predict(obs, info))


def test_mof_train_steps_its_envs_as_one_batch(tmp_path, capsys):
    status = main(["train", "--out", str(tmp_path), "--timesteps", "128", "--n-envs", "2", "--eval-freq", "0",
                   "--checkpoint-freq", "0", "--no-progress", "--perception", "oracle",
                   "--hyperparams", json.dumps(TINY_PPO | {"n_steps": 64, "batch_size": 32}),
                   "--env-config", json.dumps(SHORT_EPISODES)])
    assert status == 0
    assert "128 steps (128 asked) in" in capsys.readouterr().out
    saved = json.loads((tmp_path / "config.json").read_text())["train_config"]
    assert saved["n_envs"] == 2 and saved["perception"] == "oracle" and saved["hyperparams"]["n_steps"] == 64
    assert saved["vector_env"] is True and saved["workers"] == 1


def test_mof_eval_runs_the_shipped_ppo_model(capsys):
    assert SHIPPED_MODELS["crossing"].is_file()
    assert main(["eval", "--policy", "ppo", "--episodes", "1"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("seed 1000000: ")
    assert "| crossing | ppo | detector | 1 |" in printed
