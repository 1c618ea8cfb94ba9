"""The navigation benchmark's units of work: scenario x policy x perception cells over fixed test seeds."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from agents.catalogue import SCENARIO_IDS, WALKER_PARAMS
from agents.envs import Perception, make_env
from agents.episodes import run_episode
from agents.policies.registry import make_policy, policy_env_config
from detector.validation import merged


@dataclass(frozen=True)
class Cell:
    """One table row: a policy, reading objects through a perception, in a scenario."""

    scenario: str
    policy: str
    perception: Perception
    model_path: str | None = None
    """The learned model of a ``ppo`` cell."""
    scene: str = "default"
    """What walks and which lidar (:data:`agents.catalogue.NAVIGATION_SCENES`; ``default``: the scenario's own)."""
    params: str = "{}"
    """The scenario's ``scenario_params``, as a JSON object."""

    @property
    def key(self) -> tuple[str, str, str, str]:
        return (self.scenario, self.scene, self.policy, self.perception)


def scene_config(scenario: str, scene: str) -> dict[str, Any] | None:
    """``gym.make`` keywords that put ``scenario`` in ``scene`` (``disc-clean``: discs and the clean lidar, ...);
    None when the scenario cannot have it (its walkers are persons only)."""
    if scene == "default":
        return {}
    walker, lidar = scene.split("-")
    param = WALKER_PARAMS[scenario]
    if param is None and walker != "person":
        return None
    config: dict[str, Any] = {"lidar": {"model": lidar}}
    if param is not None:
        config["scenario_params"] = {param: f"{walker}s"}
    return config


@dataclass(frozen=True)
class Task:
    """Some episodes of one cell, run in one worker call."""

    cell: Cell
    seeds: tuple[int, ...]


def run_task(task: Task) -> list[dict[str, Any]]:
    """The episode records (with the cell's keys) of ``task``; module level so worker processes can run it."""
    cell = task.cell
    scene = scene_config(cell.scenario, cell.scene)
    if scene is None:
        raise ValueError(f"{cell.scenario} has no scene {cell.scene!r}")
    settings = merged(scene, {"scenario_params": json.loads(cell.params)})
    env = make_env(SCENARIO_IDS[cell.scenario], cell.perception,
                   merged(settings, policy_env_config(cell.policy, cell.scenario, cell.model_path)))
    try:
        policy = make_policy(cell.policy, cell.perception, cell.scenario, cell.model_path)
        records = [run_episode(env, policy, seed).to_dict() for seed in task.seeds]
    finally:
        env.close()
    keys = {"scenario": cell.scenario, "scene": cell.scene, "policy": cell.policy, "perception": cell.perception}
    return [keys | record for record in records]


__all__ = ["Cell", "Task", "run_task", "scene_config"]
