"""Stable-Baselines3 ``VecEnv`` s over the batched worlds of :mod:`mof_env.vector_env`, in one process or a few.

:class:`BatchVecEnv` steps N worlds of a
:class:`~mof_env.vector_env.MovingObstaclesVectorEnv` in this process, with
Stable-Baselines3's conventions: a world whose episode ends is reset in the
same step, its last observation in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` telling a timeout; ``infos[i]`` is
otherwise world ``i``'s own step ``info`` (compact unless asked otherwise). :class:`WorkerBatches` spreads the
worlds over K spawned worker processes, each stepping its share as one
batch, for K cores. World ``i`` of either plays the episodes of SB3's
``DummyVecEnv`` env ``i`` of single envs under the same seeds and actions.
"""

from __future__ import annotations

import multiprocessing
from multiprocessing.connection import Connection
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from mof_env.vector_env import MovingObstaclesVectorEnv


class BatchVecEnv(VecEnv):
    """The worlds of one :class:`MovingObstaclesVectorEnv` as a Stable-Baselines3 ``VecEnv`` (same-step resets)."""

    def __init__(self, vector_env: MovingObstaclesVectorEnv) -> None:
        self.vector_env = vector_env
        self._actions: np.ndarray | None = None
        super().__init__(vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space)

    def reset(self) -> VecEnvObs:
        seeds = None if all(s is None for s in self._seeds) else self._seeds
        if any(self._options):
            raise ValueError(f"the environments take no reset options, got {self._options}")
        obs, _ = self.vector_env.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async comes before step_wait"
        obs, rewards, terminated, truncated, info = self.vector_env.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        timeouts = truncated & ~terminated
        infos = [_unbatched(info, i) | {"TimeLimit.truncated": bool(t)} for i, t in enumerate(timeouts.tolist())]
        ended = np.flatnonzero(dones)
        if ended.shape[0]:
            for i in ended.tolist():
                infos[i]["terminal_observation"] = _row(obs, i)
            obs, _ = self.vector_env.reset(options={"reset_mask": dones})
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    def get_spaces(self) -> tuple[gym.Space, gym.Space]:
        """One world's observation and action spaces (what a worker tells its parent)."""
        return self.observation_space, self.action_space

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.vector_env.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._get_indices(indices):
            setattr(self.vector_env.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return [getattr(self.vector_env.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]  # the worlds are bare envs


def _row(obs: VecEnvObs, i: int) -> Any:
    """World ``i``'s observation (a copy) out of a batch (an array or a dict of arrays)."""
    if isinstance(obs, dict):
        return {k: v[i].copy() for k, v in obs.items()}
    return obs[i].copy()  # type: ignore[index]


def _unbatched(info: dict[str, Any], i: int) -> dict[str, Any]:
    """World ``i``'s own ``info`` out of a vector env's (arrays over the worlds with ``_key`` masks)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_") or not info[f"_{key}"][i]:
            continue
        out[key] = _unbatched(value, i) if isinstance(value, dict) else value[i]
    return out


def _worker(connection: Connection, make: Callable[[], MovingObstaclesVectorEnv]) -> None:
    """A worker process: builds its batch, then answers the parent's commands until ``close``.

    Each answer is ``(True, result)``, or ``(False, error)`` for a command that
    raised: the parent raises it again, the worker keeps serving.
    """
    envs = BatchVecEnv(make())
    try:
        while True:
            command, payload = connection.recv()
            if command == "close":
                break
            try:
                connection.send((True, _serve(envs, command, payload)))
            except Exception as error:  # sent back to the parent, which raises it
                connection.send((False, error))
    except KeyboardInterrupt:
        pass
    finally:
        envs.close()
        connection.close()


def _serve(envs: BatchVecEnv, command: str, payload: Any) -> Any:
    if command == "step":
        envs.step_async(payload)
        return envs.step_wait()
    if command == "reset":
        envs._seeds = payload
        return envs.reset()
    name, args, kwargs = payload
    return getattr(envs, name)(*args, **kwargs)


class WorkerBatches(VecEnv):
    """N worlds spread over K spawned worker processes, each stepping its share as one :class:`BatchVecEnv`.

    ``make(n)`` builds a batch of ``n`` worlds (a picklable callable, for the
    spawned workers); worker ``k`` holds worlds ``starts[k]`` to
    ``starts[k + 1] - 1`` in the order of the whole.
    """

    def __init__(self, make: Callable[[int], MovingObstaclesVectorEnv], num_envs: int, workers: int) -> None:
        if not 1 <= workers <= num_envs:
            raise ValueError(f"workers must lie in [1, n_envs = {num_envs}] (each holds at least one world), "
                             f"got {workers}")
        sizes = [num_envs // workers + (k < num_envs % workers) for k in range(workers)]
        self.starts = np.concatenate(([0], np.cumsum(sizes))).astype(int).tolist()
        context = multiprocessing.get_context("spawn")
        self._connections: list[Connection] = []
        self._processes = []
        for size in sizes:
            parent, child = context.Pipe()
            process = context.Process(target=_worker, args=(child, _Batch(make, size)), daemon=True)
            process.start()
            child.close()
            self._connections.append(parent)
            self._processes.append(process)
        self._closed = False
        spaces = self._call(0, "get_spaces")
        super().__init__(num_envs, *spaces)

    def _call(self, worker: int, name: str, *args: Any, **kwargs: Any) -> Any:
        self._connections[worker].send(("call", (name, args, kwargs)))
        return self._receive([worker])[0]

    def _receive(self, workers: Sequence[int]) -> list[Any]:
        """The answers of ``workers`` (all read), raising the first error among them."""
        answers = [self._connections[k].recv() for k in workers]
        for ok, value in answers:
            if not ok:
                raise value
        return [value for _, value in answers]

    def _slices(self) -> list[slice]:
        return [slice(a, b) for a, b in zip(self.starts[:-1], self.starts[1:])]

    def reset(self) -> VecEnvObs:
        if any(self._options):
            raise ValueError(f"the environments take no reset options, got {self._options}")
        for connection, part in zip(self._connections, self._slices()):
            connection.send(("reset", self._seeds[part]))
        obs = _stacked(self._receive(range(len(self._connections))))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.ndim == 0 or actions.shape[0] != self.num_envs:
            raise ValueError(f"actions must hold one row per world ({self.num_envs}), got shape {actions.shape}")
        if np.issubdtype(actions.dtype, np.floating) and not np.isfinite(actions).all():
            rows = np.flatnonzero(~np.isfinite(actions.reshape(self.num_envs, -1)).all(axis=1)).tolist()
            raise ValueError(f"actions must be finite; worlds {rows} have NaN or inf")
        for connection, part in zip(self._connections, self._slices()):
            connection.send(("step", actions[part]))

    def step_wait(self) -> VecEnvStepReturn:
        results = self._receive(range(len(self._connections)))
        obs = _stacked([r[0] for r in results])
        infos = [info for r in results for info in r[3]]
        return obs, np.concatenate([r[1] for r in results]), np.concatenate([r[2] for r in results]), infos

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for connection in self._connections:
            connection.send(("close", None))
        for process in self._processes:
            process.join()

    def _by_worker(self, indices: VecEnvIndices) -> dict[int, list[int]]:
        """The worlds of ``indices`` as local indices per worker."""
        grouped: dict[int, list[int]] = {}
        for i in self._get_indices(indices):
            k = int(np.searchsorted(self.starts, i, side="right")) - 1
            grouped.setdefault(k, []).append(i - self.starts[k])
        return grouped

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [v for k, local in self._by_worker(indices).items() for v in self._call(k, "get_attr", attr_name, local)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for k, local in self._by_worker(indices).items():
            self._call(k, "set_attr", attr_name, value, local)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        return [v for k, local in self._by_worker(indices).items()
                for v in self._call(k, "env_method", method_name, *method_args, indices=local, **method_kwargs)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class _Batch:
    """``make`` bound to a batch size (picklable, unlike a lambda)."""

    def __init__(self, make: Callable[[int], MovingObstaclesVectorEnv], size: int) -> None:
        self.make, self.size = make, size

    def __call__(self) -> MovingObstaclesVectorEnv:
        return self.make(self.size)


def _stacked(parts: Sequence[VecEnvObs]) -> VecEnvObs:
    if isinstance(parts[0], dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}  # type: ignore[index]
    return np.concatenate(parts)  # type: ignore[arg-type]


__all__ = ["BatchVecEnv", "WorkerBatches"]
