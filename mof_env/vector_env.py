"""N worlds stepped in one process as one Gymnasium ``VectorEnv``, the same episodes as N single envs.

``gym.make_vec(id, num_envs=64, vectorization_mode="vector_entry_point")``
builds :class:`MovingObstaclesVectorEnv` for every registered id. A step runs
in phases over all worlds: each world's physics substep, then one compiled
ray cast of the lidar scans due in all of them
(:func:`mof_env.raycasting.cast_batch`), then each world's scans through its
detector; at the end, the observations and rewards go into preallocated
arrays. Each world is a :class:`~mof_env.env.MovingObstaclesEnv` with its own
generator, so world ``i`` reset with seed ``s + i`` plays bit for bit the
episode of a single env reset with that seed under the same actions.

Autoreset is Gymnasium's ``NEXT_STEP`` mode: the step after a world's
episode ends resets that world alone (its action is ignored; reward 0, not
terminated, not truncated, the reset's info). ``reset(options={"reset_mask":
mask})`` resets only the masked worlds.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from mof_env.env import MovingObstaclesEnv, _StepResult
from mof_env.raycasting import cast_batch
from mof_env.world import Collision
from detector.validation import check_choice, check_int

class MovingObstaclesVectorEnv(VectorEnv):
    """``num_envs`` worlds of one configuration, stepped together in this process.

    Keyword arguments are those of :class:`~mof_env.env.MovingObstaclesEnv`
    (fields of :class:`mof_env.config.EnvConfig`), except that ``info``
    defaults to ``"compact"``: the full info (truth, detections, scans, poses
    per world) only when asked with ``info="full"``.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, render_mode: str | None = None, **config: Any) -> None:
        check_int("num_envs", num_envs, 1, 100_000)
        if render_mode is not None:
            check_choice("render_mode", render_mode, self.metadata["render_modes"])
        config.setdefault("info", "compact")
        if "max_episode_steps" in config:
            raise ValueError("the worlds end their episodes themselves: set time_limit (s), not max_episode_steps")
        self.envs = [MovingObstaclesEnv(render_mode=render_mode, **config) for _ in range(num_envs)]
        first = self.envs[0]
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.config = first.config
        self.metadata = {**self.metadata, "render_fps": first.metadata["render_fps"]}
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._observations = create_empty_array(self.single_observation_space, num_envs)
        self._rewards = np.zeros(num_envs, dtype=np.float64)
        self._terminations = np.zeros(num_envs, dtype=np.bool_)
        self._truncations = np.zeros(num_envs, dtype=np.bool_)
        self._autoreset = np.zeros(num_envs, dtype=np.bool_)
        self._latest: list[Any] = [None] * num_envs
        self._started = False

    # ---------------------------------------------------------------- reset
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every world (or those of ``options["reset_mask"]``); ``seed`` an int (world ``i`` gets
        ``seed + i``), a sequence of ``num_envs`` ints or Nones, or None."""
        seeds = self._seeds(seed)
        options = dict(options or {})
        mask = self._reset_mask(options.pop("reset_mask", None))
        if options:
            raise ValueError(f"reset() takes only the option 'reset_mask', got {sorted(options)}; settings go to "
                             "gym.make_vec(id, ...) (scenario_params, lidar, robot, ...)")
        if not self._started and not mask.all():
            raise ValueError("the first reset() resets every world: leave out reset_mask")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            self._latest[i], info = self.envs[i].reset(seed=seeds[i])
            infos = self._add_info(infos, info, i)
        self._started = True
        self._terminations[mask] = self._truncations[mask] = self._autoreset[mask] = False
        concatenate(self.single_observation_space, self._latest, self._observations)
        return self._copied_observations(), infos

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            check_int("seed", seed, 0)
            return [int(seed) + i for i in range(self.num_envs)]
        if isinstance(seed, (str, bytes)) or not isinstance(seed, Sequence | np.ndarray):
            raise TypeError(f"seed must be None, an int >= 0 or a sequence of {self.num_envs} of them, got {seed!r}")
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must hold one seed per world ({self.num_envs}), got {len(seeds)}")
        for i, s in enumerate(seeds):
            check_int(f"seed[{i}]", s, 0, optional=True)
        return [None if s is None else int(s) for s in seeds]

    def _reset_mask(self, mask: Any) -> np.ndarray:
        if mask is None:
            return np.ones(self.num_envs, dtype=np.bool_)
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), got {mask!r}")
        if not mask.any():
            raise ValueError("options['reset_mask'] must select at least one world")
        return mask

    # ----------------------------------------------------------------- step
    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every world with its row of ``actions``; a world whose episode ended last step resets instead."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        rows = self._action_rows(actions)
        stepping = np.flatnonzero(~self._autoreset).tolist()
        commands = {i: self.envs[i]._command(rows[i]) for i in stepping}  # every action checked before any moves
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(self._autoreset).tolist():
            self._latest[i], info = self.envs[i].reset()
            infos = self._add_info(infos, info, i)
        self._rewards[self._autoreset] = 0.0
        self._terminations[self._autoreset] = self._truncations[self._autoreset] = False
        collisions = self._physics(commands)
        results = {i: self.envs[i]._conclude(collisions[i]) for i in stepping}
        for i, result in results.items():
            self._latest[i] = result.observation
            self._rewards[i] = result.reward
            self._terminations[i] = result.terminated
            self._truncations[i] = result.truncated
        if self.config.info == "compact":
            infos = self._compact_infos(infos, results, collisions)
        else:
            for i, r in results.items():
                infos = self._add_info(infos, self.envs[i]._info(r.detections, r.truth, r.rewards, r.reached,
                                                                 collisions[i]), i)
        self._autoreset = self._terminations | self._truncations
        concatenate(self.single_observation_space, self._latest, self._observations)
        return (self._copied_observations(), self._rewards.copy(), self._terminations.copy(),
                self._truncations.copy(), infos)

    def _action_rows(self, actions: Any) -> list[Any]:
        """One action per world, after checking the batch's shape (and that continuous ones are finite)."""
        space = self.single_action_space
        array = np.asarray(actions)
        if array.shape != (self.num_envs, *space.shape):
            raise ValueError(f"actions must have shape {(self.num_envs, *space.shape)} (one row per world), "
                             f"got {array.shape}")
        if isinstance(space, gym.spaces.Box):
            if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
                raise TypeError(f"actions must be real numbers, got dtype {array.dtype}")
            bad = ~np.isfinite(array).all(axis=tuple(range(1, array.ndim)))
            if bad.any():
                raise ValueError(f"actions must be finite; worlds {np.flatnonzero(bad).tolist()} have NaN or inf")
        return list(array)

    def _physics(self, commands: dict[int, np.ndarray]) -> dict[int, list[Collision]]:
        """The physics substeps of the stepping worlds, sensing after each with one ray cast for all of them."""
        collisions: dict[int, list[Collision]] = {i: [] for i in commands}
        running = list(commands)
        stop_on_contact = self.config.terminate_on_collision
        for _ in range(self.config.substeps):
            if not running:
                break
            phases = []
            for i in running:
                env = self.envs[i]
                t0, new = env._advance(commands[i])
                collisions[i] += new
                requests = env._lidar_requests(t0, env._episode.world.time, cut=True)  # type: ignore[union-attr]
                phases.append((env, t0, requests))
            cast_batch([job for env, _, requests in phases for job in env._cast_requests(requests)])
            for env, t0, requests in phases:
                world = env._episode.world  # type: ignore[union-attr]
                env._take_scans(requests)
                env._sense_rest(t0, world.time)
                env._episode.path.append(world.pose[:2])  # type: ignore[union-attr]
            if stop_on_contact:
                running = [i for i in running if not collisions[i]]
        return collisions

    def _compact_infos(
        self, infos: dict[str, Any], results: dict[int, _StepResult], collisions: dict[int, list[Collision]]
    ) -> dict[str, Any]:
        """The compact info of the stepping worlds (arrays over the worlds with ``_key`` masks) added to
        ``infos`` (the resetting worlds'), laid out as Gymnasium's ``_add_info`` lays out N single envs' infos."""
        if not results:
            return infos
        n, stepping = self.num_envs, list(results)
        episodes = [self.envs[i]._episode for i in stepping]
        columns: dict[str, tuple[Any, list[Any]]] = {
            "time": (np.float64, [ep.world.time for ep in episodes]),  # type: ignore[union-attr]
            "outcome": (object, [ep.outcome for ep in episodes]),  # type: ignore[union-attr]
            "is_success": (np.bool_, [r.reached for r in results.values()]),
            "collisions": (object, [tuple(collisions[i]) for i in stepping]),
            "distance_to_goal": (np.float64, [ep.distance for ep in episodes]),  # type: ignore[union-attr]
        }
        mask = np.zeros(n, dtype=np.bool_)
        mask[stepping] = True
        for key, (kind, values) in columns.items():
            array = infos.get(key)
            if array is None:
                array = np.full(n, None, dtype=object) if kind is object else np.zeros(n, dtype=kind)
            for i, value in zip(stepping, values):
                array[i] = value
            infos[key], infos[f"_{key}"] = array, infos.get(f"_{key}", np.zeros(n, np.bool_)) | mask
        terms = infos.get("rewards", {})
        for name in results[stepping[0]].rewards:
            column = np.zeros(n)
            for i, r in results.items():
                column[i] = r.rewards[name]
            terms[name], terms[f"_{name}"] = column, mask.copy()
        infos["rewards"], infos["_rewards"] = terms, infos.get("_rewards", np.zeros(n, np.bool_)) | mask
        return infos

    def _copied_observations(self) -> Any:
        if isinstance(self._observations, dict):
            return {k: v.copy() for k, v in self._observations.items()}
        return self._observations.copy()

    # ------------------------------------------------------------ the rest
    def render(self) -> tuple[np.ndarray, ...] | None:
        """Each world's frame (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to make_vec")
            return None
        return tuple(env.render() for env in self.envs)  # type: ignore[misc]

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()


__all__ = ["MovingObstaclesVectorEnv"]
