"""Policies behind one interface, Stable-Baselines3 training, evaluation, the navigation benchmark and the ``mof`` CLI.

Public names are imported on first use, so the command line starts without
loading gymnasium, torch or the simulator:

- :class:`Policy` (``agents.policies.interface``): ``reset(scene)`` then ``predict(observation, info)``;
- :func:`make_policy`, :data:`POLICY_NAMES` (``agents.policies.registry``): every policy by name;
- :class:`Scene`, :func:`scene_of` (``agents.scene``): an episode's map, start, goal and robot;
- :func:`run_episode`, :class:`EpisodeRecord` (``agents.episodes``): one measured episode;
- :class:`TrainConfig` (``agents.training.config``), :func:`train` (``agents.training.runs``): PPO / SAC
  training runs;
- :class:`SweepConfig`, :func:`prepare_sweep` (``agents.training.sweep``): hyperparameter sweeps;
- :class:`NavigationBenchConfig`, :func:`run_benchmark` (``agents.bench.navigation_runner``): the benchmark.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "Policy": "agents.policies.interface",
    "make_policy": "agents.policies.registry",
    "POLICY_NAMES": "agents.catalogue",
    "Scene": "agents.scene",
    "scene_of": "agents.scene",
    "run_episode": "agents.episodes",
    "EpisodeRecord": "agents.episodes",
    "TrainConfig": "agents.training.config",
    "train": "agents.training.runs",
    "SweepConfig": "agents.training.sweep",
    "prepare_sweep": "agents.training.sweep",
    "NavigationBenchConfig": "agents.bench.navigation_runner",
    "run_benchmark": "agents.bench.navigation_runner",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module 'agents' has no attribute {name!r}")
    return getattr(importlib.import_module(_HOMES[name]), name)
