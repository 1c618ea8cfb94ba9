"""The environment ids registered for ``gym.make`` under the ``mof_env/`` namespace."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from mof_env.paper_cases import CASES

ENTRY_POINT = "mof_env.env:MovingObstaclesEnv"
VECTOR_ENTRY_POINT = "mof_env.vector_env:MovingObstaclesVectorEnv"


def paper_case_id(case: str) -> str:
    """The registered id of one of the paper's cases, e.g. ``crossing`` -> ``mof_env/PaperCrossing-v0``."""
    names = {"moving_sensor": "MovingSensor", "stop": "SuddenStop", "start": "SuddenStart",
             "reverse": "SuddenReverse", "turn": "SuddenTurn"}
    return f"mof_env/Paper{names.get(case, case.capitalize())}-v0"


ENV_IDS: dict[str, dict[str, Any]] = {
    "mof_env/Navigation-v0": {"scenario": "navigation"},
    "mof_env/Crossing-v0": {"scenario": "crossing"},
    "mof_env/Office-v0": {"scenario": "office"},
    "mof_env/OfficePeople-v0": {"scenario": "office_people"},
    "mof_env/OfficePeopleBlind-v0": {"scenario": "office_people", "scenario_params": {"inattentive_share": 1.0}},
    "mof_env/CrowdNavCircle-v0": {"scenario": "crowdnav_circle"},
    **{paper_case_id(case): {"scenario": "paper_case", "scenario_params": {"case": case}} for case in CASES},
}
"""Every registered id and the config it starts from (scenario defaults come on top of nothing else)."""


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` (again registering an id is a no-op), for ``gym.make`` and for
    ``gym.make_vec(id, num_envs, vectorization_mode="vector_entry_point")`` (:mod:`mof_env.vector_env`)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT, kwargs=kwargs,
                         disable_env_checker=False)


__all__ = ["ENV_IDS", "ENTRY_POINT", "VECTOR_ENTRY_POINT", "paper_case_id", "register_envs"]
