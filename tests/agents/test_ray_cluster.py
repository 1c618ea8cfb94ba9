"""``mof bench navigation --backend ray`` and sweeps on a real local cluster of two nodes, reached as a user
reaches one: through ``RAY_ADDRESS`` or the address. Its episodes and trials equal those run locally, and the
cluster outlives the run."""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path
from typing import Iterator

import pytest

from agents.bench.navigation import register_navigation
from agents.bench.navigation_runner import NavigationBenchConfig, run_benchmark

TINY = ["--scenarios", "crossing", "--policies", "straight", "--perceptions", "oracle", "--episodes", "2",
        "--chunk", "1", "--workers", "1", "--no-plots", "--no-progress"]
"""The smallest benchmark: one cell, two episodes, a task each."""


@pytest.fixture(scope="module")
def cluster() -> Iterator[object]:
    """A head and one worker node of one CPU each, their session files in a short temporary folder (Ray's
    socket paths must stay under 108 characters)."""
    pytest.importorskip("ray", reason="the ray backend needs Ray installed (pip install ray)")
    from ray.cluster_utils import Cluster

    with tempfile.TemporaryDirectory(prefix="ray", ignore_cleanup_errors=True) as folder:
        with pytest.MonkeyPatch.context() as patch:
            patch.setenv("RAY_TMPDIR", folder)
            nodes = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
            try:
                nodes.add_node(num_cpus=1)
                nodes.wait_for_nodes()
                yield nodes
            finally:
                nodes.shutdown()


def _bench(out: Path, *options: str) -> list[dict[str, str]]:
    """Run ``mof bench navigation`` on the tiny benchmark into ``out``; its episodes.csv rows, sorted."""
    parser = argparse.ArgumentParser()
    register_navigation(parser.add_subparsers())
    args = parser.parse_args(["navigation", "--out", str(out), *TINY, *options])
    assert args.handler(args) == 0
    with open(out / "episodes.csv", newline="") as file:
        return sorted(csv.DictReader(file), key=lambda row: sorted(row.items()))


def test_a_two_node_cluster_at_ray_address_gives_the_process_backends_episodes(cluster, monkeypatch, tmp_path):
    import ray

    assert len(cluster.list_all_nodes()) == 2
    monkeypatch.setenv("RAY_ADDRESS", cluster.address)
    on_cluster = _bench(tmp_path / "ray", "--backend", "ray")
    monkeypatch.delenv("RAY_ADDRESS")
    locally = _bench(tmp_path / "process", "--backend", "process")
    assert len(on_cluster) == 2
    assert on_cluster == locally
    assert not ray.is_initialized()  # the run ended its connection ...
    assert cluster.head_node.remaining_processes_alive()  # ... and left the cluster running
    assert all(node.remaining_processes_alive() for node in cluster.worker_nodes)


def test_a_connection_made_before_the_run_is_left_open(cluster):
    import ray

    ray.init(address=cluster.address, log_to_driver=False)
    try:
        assert len([node for node in ray.nodes() if node["Alive"] and node["Resources"].get("CPU")]) == 2
        config = NavigationBenchConfig(scenarios=("crossing",), policies=("straight",), perceptions=("oracle",),
                                       episodes=1, workers=1, backend="ray")
        records, _ = run_benchmark(config, progress=False)
        assert [r["seed"] for r in records] == [t.seeds[0] for t in config.tasks()]
        assert ray.is_initialized()
    finally:
        ray.shutdown()


def test_ray_address_is_for_the_ray_backend():
    with pytest.raises(ValueError, match="ray_address is for the ray backend"):
        NavigationBenchConfig(ray_address="auto")
    with pytest.raises(TypeError, match="ray_address must be a cluster address"):
        NavigationBenchConfig(backend="ray", ray_address="")


def test_a_sweep_on_the_cluster_at_ray_address_gives_the_trials_of_one_run_in_process(cluster, tmp_path):
    import ray

    pytest.importorskip("optuna", reason="sweeps need Optuna (pip install optuna)")
    from agents.training.sweep import Sweep, SweepConfig, run_trial

    base = {"env_id": "mof_env/Crossing-v0", "perception": "oracle", "total_timesteps": 64, "n_envs": 1,
            "eval_freq": 0, "hyperparams": {"n_steps": 64, "batch_size": 32, "n_epochs": 1},
            "env_config": {"time_limit": 2.0}}
    space = {"hyperparams.learning_rate": {"log_uniform": [1e-4, 1e-2]}, "hyperparams.gamma": {"uniform": [0.9, 0.99]}}
    config = SweepConfig(space=space, base=base, trials=3, parallel=2, eval_episodes=1, backend="ray",
                         ray_address=cluster.address)
    on_cluster = Sweep(config).run(tmp_path / "ray")
    in_process = Sweep(config).run(tmp_path / "local", runner=lambda configs, episodes: (
        run_trial(c, episodes) for c in configs))
    kept = ("trial", "values", "success", "reward", "timesteps", "train_config")
    assert [{k: r[k] for k in kept} for r in on_cluster] == [{k: r[k] for k in kept} for r in in_process]
    assert all((tmp_path / "ray" / f"trial_{r['trial']:03d}" / "model.zip").stat().st_size > 0 for r in on_cluster)
    assert not ray.is_initialized()
    assert cluster.head_node.remaining_processes_alive()
