"""``mof bench navigation --backend ray`` on a real local cluster of two nodes, reached as a user reaches one:
through ``RAY_ADDRESS``. Its episodes equal the process backend's, and the cluster outlives the run."""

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
