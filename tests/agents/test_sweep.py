"""Hyperparameter sweeps (``mof sweep``): the search space, the checks before any trial, and real tiny sweeps."""

from __future__ import annotations

import json
import math

import pytest

from agents.cli import main
from agents.training.sweep import (SweepConfig, Sweep, parse_space, prepare_sweep, ranked, run_trial,
                                   with_values)

pytest.importorskip("optuna", reason="sweeps need Optuna (pip install optuna)")

BASE = {"env_id": "mof_env/Crossing-v0", "perception": "oracle", "total_timesteps": 128, "n_envs": 2,
        "eval_freq": 0, "hyperparams": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        "env_config": {"time_limit": 2.0}}
"""Trials of two rollouts of 64 steps in two worlds, on episodes of 2 s."""

SPACE = {"hyperparams.learning_rate": {"log_uniform": [1e-4, 1e-2]},
         "hyperparams.gamma": {"uniform": [0.9, 0.99]},
         "hyperparams.n_epochs": {"int": [1, 3]},
         "hyperparams.policy_kwargs.net_arch": {"choice": [[16], [32, 32]]}}


@pytest.mark.parametrize(("space", "message"), [
    ({}, "non-empty JSON object"),
    ({"learning_rate": {"uniform": [0, 1]}}, "'learning_rate' is not a TrainConfig field"),
    ({"seed.x": {"int": [0, 1]}}, "'seed.x' is not a TrainConfig field or a path into"),
    ({"hyperparams": {"choice": [{}]}}, "'hyperparams' is not a TrainConfig field or a path into"),
    ({"seed": {"normal": [0, 1]}}, r"kind must be one of \['uniform', 'log_uniform', 'int', 'choice'\]"),
    ({"seed": {"int": [0, 1], "choice": [1]}}, "must be one of {KIND: \\[...\\]}"),
    ({"seed": {"int": [0.5, 3]}}, "int needs \\[low, high\\], two integers"),
    ({"residual": {"uniform": [1.0, 0.5]}}, "uniform needs low < high"),
    ({"residual": {"uniform": [0, math.inf]}}, "two numbers"),
    ({"hyperparams.learning_rate": {"log_uniform": [0, 1e-3]}}, "log_uniform needs 0 < low < high"),
    ({"policy_net": {"choice": []}}, "choice needs at least one value"),
    ({"policy_net": {"choice": "mlp"}}, "choice needs a list"),
])
def test_a_bad_search_space_is_refused_naming_the_setting(space, message):
    with pytest.raises(ValueError, match=message):
        parse_space(space)


def test_settings_are_set_along_their_paths_without_touching_the_base():
    base = {"hyperparams": {"n_steps": 64}, "seed": 1}
    result = with_values(base, {"hyperparams.policy_kwargs.net_arch": [8], "hyperparams.gamma": 0.9, "seed": 2})
    assert result == {"hyperparams": {"n_steps": 64, "gamma": 0.9, "policy_kwargs": {"net_arch": [8]}}, "seed": 2}
    assert base == {"hyperparams": {"n_steps": 64}, "seed": 1}


def test_bad_sweep_settings_and_bad_runs_are_refused_before_any_trial(tmp_path):
    with pytest.raises(ValueError, match="trials must lie in"):
        SweepConfig(space=SPACE, trials=0)
    with pytest.raises(ValueError, match=r"metric must be one of \['success', 'reward'\]"):
        SweepConfig(space=SPACE, metric="return")
    with pytest.raises(ValueError, match="ray_address is for the ray backend"):
        SweepConfig(space=SPACE, ray_address="auto")
    with pytest.raises(ValueError, match=r"unknown PPO hyperparameter\(s\) \['learning_rat'\]"):
        prepare_sweep(SweepConfig(space={"hyperparams.learning_rat": {"uniform": [0.1, 0.2]}}, base=BASE))
    with pytest.raises(ValueError, match="residual must lie in"):
        prepare_sweep(SweepConfig(space={"residual": {"uniform": [1.0, 3.0]}}, base=BASE))
    with pytest.raises(ValueError, match="unknown environment id .mof_env/Nowhere-v0."):
        prepare_sweep(SweepConfig(space=SPACE, base=BASE | {"env_id": "mof_env/Nowhere-v0"}))
    assert main(["sweep", "--out", str(tmp_path / "out"), "--space", str(tmp_path / "missing.json")]) == 2
    assert not (tmp_path / "out").exists()


def test_trials_are_ranked_by_the_metric_then_the_other_one():
    records = [{"trial": 0, "success": 0.5, "reward": 1.0}, {"trial": 1, "success": 0.5, "reward": 2.0},
               {"trial": 2, "success": 0.2, "reward": 9.0}, {"trial": 3, "success": 0.5, "reward": 2.0}]
    assert [r["trial"] for r in ranked(records, "success")] == [1, 3, 0, 2]
    assert [r["trial"] for r in ranked(records, "reward")] == [2, 1, 3, 0]


def _in_process(configs, episodes):
    for config in configs:
        yield run_trial(config, episodes)


def _without_timings(records):
    """The records without what differs between runs (times, where the model went), as JSON (nan as NaN)."""
    kept = [{k: v for k, v in r.items() if k not in ("train_seconds", "eval_seconds", "steps_per_second", "model")}
            for r in records]
    return json.dumps(kept)


def test_a_sweep_on_worker_processes_gives_the_trials_of_one_run_in_process(tmp_path):
    config = SweepConfig(space=SPACE, base=BASE, trials=3, parallel=2, eval_episodes=2, seed=3)
    records = prepare_sweep(config).run(tmp_path / "processes")
    again = Sweep(config).run(tmp_path / "in_process", runner=_in_process)
    assert _without_timings(records) == _without_timings(again)
    assert [r["trial"] for r in records] == [0, 1, 2]
    for record in records:
        values = record["values"]
        assert 1e-4 <= values["hyperparams.learning_rate"] <= 1e-2
        assert 0.9 <= values["hyperparams.gamma"] <= 0.99
        assert values["hyperparams.n_epochs"] in (1, 2, 3)
        assert values["hyperparams.policy_kwargs.net_arch"] in ([16], [32, 32])
        trained = json.loads((tmp_path / "processes" / f"trial_{record['trial']:03d}" / "config.json").read_text())
        assert trained["train_config"]["hyperparams"]["gamma"] == values["hyperparams.gamma"]
        assert trained["train_config"]["hyperparams"]["n_steps"] == 64
        assert record["timesteps"] == 128
        assert 0.0 <= record["success"] <= 1.0
    assert len({json.dumps(r["values"], sort_keys=True) for r in records}) == 3
    summary = json.loads((tmp_path / "processes" / "sweep.json").read_text())
    assert summary["best_trial"] == ranked(records, "success")[0]["trial"]
    assert [t["values"] for t in summary["trials"]] == [r["values"] for r in records]


def test_mof_sweep_prints_the_table_and_the_best_trial(tmp_path, capsys):
    (tmp_path / "space.json").write_text(json.dumps({"hyperparams.learning_rate": {"log_uniform": [1e-4, 1e-2]}}))
    (tmp_path / "base.json").write_text(json.dumps(BASE))
    status = main(["sweep", "--out", str(tmp_path / "out"), "--space", str(tmp_path / "space.json"), "--config",
                   str(tmp_path / "base.json"), "--trials", "2", "--parallel", "1", "--eval-episodes", "1",
                   "--metric", "reward", "--sampler", "random", "--timesteps", "64", "--n-envs", "1"])
    out = capsys.readouterr().out
    assert status == 0
    assert "| trial | hyperparams.learning_rate | success | reward |" in out
    assert "best: trial " in out
    summary = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert summary["sweep"]["metric"] == "reward" and summary["sweep"]["sampler"] == "random"
    assert [t["timesteps"] for t in summary["trials"]] == [64, 64]
    assert all(t["train_config"]["n_envs"] == 1 for t in summary["trials"])
    best = max(summary["trials"], key=lambda t: (t["reward"], t["success"], -t["trial"]))
    assert summary["best_trial"] == best["trial"]
