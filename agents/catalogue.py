"""Names the command line offers (policies, scenarios, perceptions), kept free of heavy imports."""

from __future__ import annotations

from typing import Literal

POLICY_DESCRIPTIONS = {
    "flowfield": "this project's dipole flow field",
    "flowfield_published": "the dipole flow field as published",
    "base_field": "the base flow field without dipoles",
    "apf": "an artificial potential field",
    "orca": "ORCA",
    "straight": "straight to the goal",
    "ppo": "the pretrained PPO agent of the scenario, or a given model",
}
"""Every policy by name, with what it is."""
POLICY_NAMES = tuple(POLICY_DESCRIPTIONS)

SCENARIO_IDS = {
    "crossing": "mof_env/Crossing-v0",
    "crowdnav_circle": "mof_env/CrowdNavCircle-v0",
    "office": "mof_env/Office-v0",
    "office_people": "mof_env/OfficePeople-v0",
    "office_people_blind": "mof_env/OfficePeopleBlind-v0",
    "navigation": "mof_env/Navigation-v0",
}
"""Scenario names (the same for ``mof demo``, ``eval``, ``train`` and ``bench``) and the environments they run."""

SCENARIO_ALIASES = {"crowd": "crowdnav_circle", "room": "navigation"}
"""Short names accepted wherever a scenario name is."""

Perception = Literal["detector", "oracle"]
PERCEPTIONS: tuple[Perception, ...] = ("detector", "oracle")
"""``detector``: objects as the detector reports them; ``oracle``: the true obstacle states."""

DEFAULT_SCENARIOS = ("crossing", "crowdnav_circle", "office")
DEFAULT_POLICIES = ("flowfield", "base_field", "apf", "orca", "straight", "ppo")
BACKENDS = ("process", "ray")
ALGORITHMS = ("ppo", "sac")
"""Stable-Baselines3 algorithms ``mof train`` offers."""


def policies_help() -> str:
    """The policy names with what each is, for a command's help."""
    return "; ".join(f"{name}: {what}" for name, what in POLICY_DESCRIPTIONS.items())


def scenario_name(text: str) -> str:
    """The scenario ``text`` names (an alias resolved); a ValueError listing the names otherwise."""
    name = SCENARIO_ALIASES.get(text, text)
    if name not in SCENARIO_IDS:
        aliases = ", ".join(f"{a} = {n}" for a, n in SCENARIO_ALIASES.items())
        raise ValueError(f"unknown scenario {text!r}; choose from {list(SCENARIO_IDS)} (aliases: {aliases})")
    return name


Walker = Literal["disc", "person"]
LidarModel = Literal["clean", "realistic"]
SCENES: tuple[tuple[Walker, LidarModel], ...] = (
    ("disc", "clean"), ("person", "clean"), ("disc", "realistic"), ("person", "realistic"),
)
"""(object, lidar model) of the scenes every detector-benchmark case runs in, in the table's order."""
SCENE_NAMES = tuple(f"{walker}-{lidar}" for walker, lidar in SCENES)
"""The scenes as ``mof bench detector --scene`` names them."""
NAVIGATION_SCENES = ("default", *SCENE_NAMES)
"""The scenes ``mof bench navigation --scenes`` runs: the scenario's own defaults, or one of :data:`SCENES`."""
WALKER_PARAMS: dict[str, str | None] = {
    "crossing": "walkers", "navigation": "walkers", "office": "walkers", "crowdnav_circle": "humans",
    "office_people": None, "office_people_blind": None,
}
"""The scenario parameter that makes its walkers discs or persons (None: persons only)."""


__all__ = ["ALGORITHMS", "BACKENDS", "DEFAULT_POLICIES", "POLICY_DESCRIPTIONS", "DEFAULT_SCENARIOS", "NAVIGATION_SCENES",
           "PERCEPTIONS", "POLICY_NAMES", "Perception", "SCENARIO_ALIASES", "SCENARIO_IDS", "SCENE_NAMES", "SCENES",
           "WALKER_PARAMS", "LidarModel", "Walker", "policies_help", "scenario_name"]
