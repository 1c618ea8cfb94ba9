"""Every policy by name, built for one scenario and perception."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from agents.catalogue import POLICY_NAMES
from agents.baseline_policies import Orca, PotentialField, StraightToGoal
from agents.envs import PERCEPTIONS, Perception
from agents.flowfield_policy import FlowFieldPolicy
from agents.learned_policy import StableBaselinesPolicy, shipped_model
from agents.policy import Policy
from flowfield import FlowFieldConfig
from mof_env.validation import check_choice

_BUILDERS: dict[str, Callable[[Perception], Policy]] = {
    "flowfield": lambda p: FlowFieldPolicy(p),
    "flowfield_published": lambda p: FlowFieldPolicy(p, FlowFieldConfig.published(), name="flowfield_published"),
    "base_field": lambda p: FlowFieldPolicy(p, dipoles=False, name="base_field"),
    "apf": lambda p: PotentialField(p),
    "orca": lambda p: Orca(p),
    "straight": lambda p: StraightToGoal(),
}


def make_policy(name: str, perception: Perception = "detector", scenario: str = "crossing",
                model_path: str | Path | None = None) -> Policy:
    """The policy ``name`` reading objects through ``perception``.

    Learned agents observe what the environment gives them (``detected`` or
    ``oracle`` observations); ``ppo`` loads ``model_path``, else the model
    shipped for ``scenario``.
    """
    check_choice("policy", name, POLICY_NAMES)
    check_choice("perception", perception, PERCEPTIONS)
    if name == "ppo":
        return StableBaselinesPolicy(model_path or shipped_model(scenario), name="ppo")
    return _BUILDERS[name](perception)


__all__ = ["POLICY_NAMES", "make_policy"]
