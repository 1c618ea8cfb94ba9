"""Building the environments that policies are trained and evaluated on, by registered id and perception."""

from __future__ import annotations

import difflib
from typing import Any, Mapping

import gymnasium as gym

from agents.catalogue import PERCEPTIONS, Perception
from mof_env.observations import ObservationConfig
from mof_env.vector_env import MovingObstaclesVectorEnv
from detector.validation import check_choice, merged

OBSERVATION_OF: dict[Perception, str] = {"detector": "detected", "oracle": "oracle"}
"""The observation type each perception gives a learned agent."""
OBJECT_PARTS = tuple(OBSERVATION_OF.values())


def qualified_id(env_id: str) -> str:
    """``env_id`` in the ``module:id`` form, so spawned worker processes import and register ``mof_env`` first."""
    if not isinstance(env_id, str) or not env_id:
        raise TypeError(f"env_id must be a registered environment id, got {env_id!r}")
    return env_id if ":" in env_id or not env_id.startswith("mof_env/") else f"mof_env:{env_id}"


def check_env_id(env_id: str) -> None:
    """Raise unless ``env_id`` (or ``module:id``) is registered; the error suggests the closest id and lists ours."""
    import mof_env  # noqa: F401 - registers the project's environments

    name = qualified_id(env_id).rpartition(":")[2]
    if name in gym.registry:
        return
    ours = sorted(k for k in gym.registry if k.startswith("mof_env/"))
    close = difflib.get_close_matches(name, list(gym.registry), 1, cutoff=0.6)
    hint = f"did you mean {close[0]!r}? " if close else ""
    raise ValueError(f"unknown environment id {env_id!r}; {hint}the project's environments: {ours} "
                     "(any id registered with gymnasium works)")


def observation_through(perception: Perception, observation: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Observation settings whose objects are read through ``perception``: the type, or a Dict's object part.

    A ``lidar`` observation reads no objects and is kept as it is.
    """
    check_choice("perception", perception, PERCEPTIONS)
    settings = dict(observation or {})
    own = OBSERVATION_OF[perception]
    kind = settings.get("type", "detected")
    if kind == "dict":
        keys = settings.get("dict_keys", ObservationConfig.dict_keys)
        settings["dict_keys"] = [own if k in OBJECT_PARTS else k for k in keys]
    elif kind != "lidar":
        settings["type"] = own
    return settings


def env_kwargs(perception: Perception, env_config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``gym.make`` keywords for ``perception`` on top of ``env_config``.

    The objects of the observation are read through ``perception``
    (:func:`observation_through`). The oracle reads true obstacle states, so
    its environments skip the detector (the lidar keeps running for
    lidar-reading policies).
    """
    check_choice("perception", perception, PERCEPTIONS)
    own: dict[str, Any] = {"observation": observation_through(perception, (env_config or {}).get("observation"))}
    if perception == "oracle":
        own["detector"] = {"enabled": False}
    return merged(dict(env_config or {}), own)


def check_full_info(env: gym.Env, reader: str) -> None:
    """Raise unless ``env`` gives the full ``info`` that ``reader`` reads (the truth, detections, scan, poses)."""
    if env.unwrapped.config.info != "full":
        raise ValueError(f"{reader} reads the full info (truth, detections, scan, poses); make the env without "
                         f"info={env.unwrapped.config.info!r}")


def make_env(env_id: str, perception: Perception, env_config: Mapping[str, Any] | None = None) -> gym.Env:
    """The environment ``env_id`` observed through ``perception``; ``env_config`` as ``gym.make`` keywords."""
    return gym.make(qualified_id(env_id), **env_kwargs(perception, env_config))


def make_batch(
    env_id: str, perception: Perception, num_envs: int, env_config: Mapping[str, Any] | None = None
) -> MovingObstaclesVectorEnv:
    """``num_envs`` worlds of ``env_id`` stepped as one batch (:mod:`mof_env.vector_env`), as :func:`make_env`
    makes one; the compact ``info`` unless ``env_config`` asks for the full one."""
    kwargs = env_kwargs(perception, env_config)
    return gym.make_vec(qualified_id(env_id), num_envs=num_envs, vectorization_mode="vector_entry_point",
                        **kwargs).unwrapped


__all__ = ["OBJECT_PARTS", "OBSERVATION_OF", "PERCEPTIONS", "Perception", "check_env_id", "check_full_info", "env_kwargs",
           "make_batch", "make_env", "observation_through", "qualified_id"]
