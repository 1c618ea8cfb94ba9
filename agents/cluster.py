"""A Ray cluster for the navigation benchmark's and the sweeps' tasks: joined at an address, or started locally.

On a cluster of several machines every node that runs tasks needs this
project installed at the driver's version; :func:`ray_cluster` checks that
before any task runs, and ends only what it began.
"""

from __future__ import annotations

import contextlib
import os
from typing import Any, Iterator

DISTRIBUTION = "moving-objects-flow"
"""The distribution every Ray node that runs tasks must have installed."""


def _check_nodes(ray: Any) -> None:
    """A ValueError unless every live node with CPUs has :data:`DISTRIBUTION` installed at the driver's version."""
    from importlib.metadata import version
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    nodes = [node for node in ray.nodes() if node["Alive"] and node["Resources"].get("CPU", 0) > 0]
    if not nodes:
        raise ValueError("the Ray cluster has no live node with a CPU to run tasks on")
    probe = ray.remote(num_cpus=0, max_retries=0)(version)  # a standard-library function: any node can load it
    found = [probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"], soft=False))
             .remote(DISTRIBUTION) for node in nodes]
    expected = version(DISTRIBUTION)
    for node, result in zip(nodes, found):
        try:
            installed = ray.get(result)
        except ray.exceptions.RayTaskError:
            installed = None
        if installed != expected:
            raise ValueError(f"Ray node {node['NodeManagerAddress']} has {DISTRIBUTION} {installed or 'not installed'}"
                             f", the driver {expected}: install the driver's version on every node "
                             f"(pip install '{DISTRIBUTION}[sim,rl,cluster]')")


def _connect(ray: Any, address: str | None, workers: int) -> bool:
    """Connect to the cluster at ``address``, or start a local one of ``workers`` CPUs; whether this call made
    the connection (and so must end it)."""
    if ray.is_initialized():
        return False
    if address:
        ray.init(address=address, log_to_driver=False)  # the cluster's CPUs, not ``workers``
    else:
        ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
    return True


@contextlib.contextmanager
def ray_cluster(address: str | None, workers: int) -> Iterator[Any]:
    """The ``ray`` module, connected to the cluster at ``address`` (else ``RAY_ADDRESS``, else a local one of
    ``workers`` CPUs started here), its nodes checked; on leaving, only a connection made here is ended."""
    try:
        import ray
    except ImportError:
        raise ValueError("the ray backend needs Ray: pip install 'moving-objects-flow[cluster]'") from None
    address = address or os.environ.get("RAY_ADDRESS") or None
    started = _connect(ray, address, workers)
    try:
        if address:
            _check_nodes(ray)
        yield ray
    finally:
        if started:
            ray.shutdown()


__all__ = ["DISTRIBUTION", "ray_cluster"]
