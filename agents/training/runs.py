"""Training Stable-Baselines3 agents (PPO, SAC) on the environments, with everything needed to reproduce a run.

:func:`prepare` checks a :class:`TrainConfig` and builds its environments
and model before anything is written; :meth:`Trainer.train` then writes into
the output directory: ``model.zip`` (the final model), ``config.json`` (the
exact :class:`TrainConfig`, the environment steps asked, planned and run, and
library versions), ``best/best_model.zip`` and ``eval/evaluations.npz`` from
the evaluation callback, ``checkpoints/`` and, when asked, ``tensorboard/``.
Training collects whole rounds (PPO: rollouts of ``n_steps`` per env), so it
runs the asked steps rounded up to a whole number of rounds.

``policy_net`` ``attention`` puts :class:`agents.policies.attention.CrowdAttention`
in the policy's ``policy_kwargs``; Stable-Baselines3 saves that in
``model.zip``, so the model reloads with its extractor by itself.
"""

from __future__ import annotations

import difflib
import functools
import importlib.util
import inspect
import json
import math
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import gymnasium as gym

from agents.envs import OBJECT_PARTS, check_env_id, make_batch, make_env, qualified_id
from agents.policies.residual import ResidualFlowField
from agents.seeds import TRAIN_START, validation_seeds
from agents.training.config import ALGORITHMS, SEED_STRIDE, TrainConfig
from mof_env.vector_env import MovingObstaclesVectorEnv

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

SET_BY_THE_RUN = ("policy", "env", "seed", "tensorboard_log", "verbose", "device", "_init_setup_model")
"""Constructor keywords of an algorithm that the run sets itself (not ``hyperparams``)."""


@dataclass(frozen=True)
class TrainResult:
    """Where the model went, and how fast training ran."""

    model_path: Path
    config_path: Path
    timesteps: int
    """Environment steps run (whole rollouts: can be more than asked)."""
    seconds: float
    asked: int
    """Environment steps asked for (``total_timesteps``)."""

    @property
    def steps_per_second(self) -> float:
        return self.timesteps / self.seconds


class FixedSeeds(gym.Wrapper):
    """Resets with the next seed of a fixed list (cycling), so every evaluation round meets the same episodes."""

    def __init__(self, env: gym.Env, seeds: list[int]) -> None:
        super().__init__(env)
        self.seeds = list(seeds)
        self.index = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        seed = self.seeds[self.index % len(self.seeds)]
        self.index += 1
        return self.env.reset(seed=seed, options=options)


def _train_env(config: TrainConfig) -> gym.Env:
    """One training environment (module level so spawned workers can build it).

    A plain agent learns from observations and rewards alone, so its
    environments send the compact ``info`` (unless ``env_config`` says
    otherwise); the residual wrapper reads the full one.
    """
    if config.residual:
        return ResidualFlowField(make_env(config.env_id, config.perception, config.env_config), config.perception,
                                 config.residual)
    return make_env(config.env_id, config.perception, {"info": "compact"} | dict(config.env_config))


def _eval_env(config: TrainConfig) -> gym.Env:
    return FixedSeeds(_train_env(config), validation_seeds(config.eval_episodes))


def batched(config: TrainConfig) -> bool:
    """Whether ``config``'s worlds are stepped in batches: ``vector_env``, no residual, an id with a vector entry point."""
    if not config.vector_env or config.residual:
        return False
    import mof_env  # noqa: F401 - registers the project's environments

    return gym.spec(qualified_id(config.env_id).rpartition(":")[2]).vector_entry_point is not None


def _train_batch(config: TrainConfig, num_envs: int) -> MovingObstaclesVectorEnv:
    """``num_envs`` training worlds in one batch, with the compact ``info`` unless ``env_config`` says otherwise."""
    return make_batch(config.env_id, config.perception, num_envs, {"info": "compact"} | dict(config.env_config))


def make_vec_env(config: TrainConfig) -> VecEnv:
    """The ``n_envs`` training environments, seeded from the train range: batched worlds (:func:`batched`) in
    this process or spread over ``workers`` spawned ones; else single envs, in spawned processes when more than one."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    from agents.training.vector import BatchVecEnv, WorkerBatches

    vec: VecEnv
    if batched(config):
        make = functools.partial(_train_batch, config)
        vec = BatchVecEnv(make(config.n_envs)) if config.workers == 1 else WorkerBatches(make, config.n_envs,
                                                                                          config.workers)
    elif config.n_envs == 1:
        vec = DummyVecEnv([functools.partial(_train_env, config)])
    else:
        vec = SubprocVecEnv([functools.partial(_train_env, config) for _ in range(config.n_envs)],
                            start_method="spawn")
    vec.seed(TRAIN_START + config.seed * SEED_STRIDE)
    return VecMonitor(vec)


def algorithm_class(algo: str) -> type[BaseAlgorithm]:
    """The Stable-Baselines3 class of ``algo`` (``ppo`` or ``sac``)."""
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[algo]


def valid_hyperparams(algo: str) -> list[str]:
    """The constructor keywords of ``algo`` that ``hyperparams`` may set."""
    names = inspect.signature(algorithm_class(algo).__init__).parameters
    return sorted(set(names) - {"self", *SET_BY_THE_RUN})


def check_hyperparams(algo: str, hyperparams: Mapping[str, Any]) -> None:
    """Raise unless every key of ``hyperparams`` is a keyword of ``algo``; the error lists the valid ones."""
    valid = valid_hyperparams(algo)
    unknown = sorted(set(hyperparams) - set(valid))
    if not unknown:
        return
    hints = [f"{close[0]!r} for {name!r}" for name in unknown if (close := difflib.get_close_matches(name, valid, 1))]
    hint = f" (did you mean {', '.join(hints)}?)" if hints else ""
    raise ValueError(f"unknown {algo.upper()} hyperparameter(s) {unknown}{hint}; valid: {valid}")


def check_tensorboard(config: TrainConfig) -> None:
    """Raise when ``config`` asks for TensorBoard logs and the tensorboard package is missing."""
    if config.tensorboard and importlib.util.find_spec("tensorboard") is None:
        raise ValueError("--tensorboard needs the tensorboard package: pip install tensorboard "
                         "(it comes with the rl extra: pip install 'moving-objects-flow[rl]')")


def attention_objects(config: TrainConfig) -> int:
    """The object rows (``max_objects``) of ``config``'s observation, which ``policy_net`` ``attention`` reads.

    Raises a ValueError when the observation holds no flat object rows
    (a ``lidar`` or ``dict`` observation).
    """
    env = _train_env(config)
    try:
        observation = env.unwrapped.config.observation
    finally:
        env.close()
    if observation.type not in OBJECT_PARTS:
        raise ValueError(f"policy_net 'attention' reads the flat {' or '.join(map(repr, OBJECT_PARTS))} observation "
                         f"(rows of objects, then goal and velocity), but {config.env_id} gives {observation.type!r}; "
                         "set env_config observation type to 'detected' (or leave it out), or use policy_net 'mlp'")
    return observation.max_objects


def algorithm_kwargs(config: TrainConfig, max_objects: int | None = None) -> dict[str, Any]:
    """The constructor keywords of ``config``'s algorithm: ``hyperparams``, with the attention extractor in
    ``policy_kwargs`` when ``policy_net`` is ``attention`` (over ``max_objects`` rows, else read from the env)."""
    kwargs = dict(config.hyperparams)
    if config.policy_net == "attention":
        from agents.policies.attention import CrowdAttention

        policy = dict(kwargs.get("policy_kwargs") or {})
        if "features_extractor_class" in policy:
            raise ValueError("policy_net 'attention' sets features_extractor_class itself: leave it out of "
                             "hyperparams' policy_kwargs (features_extractor_kwargs may set the extractor's widths)")
        extractor = {"max_objects": max_objects or attention_objects(config)}
        policy["features_extractor_class"] = CrowdAttention
        policy["features_extractor_kwargs"] = extractor | dict(policy.get("features_extractor_kwargs") or {})
        kwargs["policy_kwargs"] = policy
    return kwargs


def build_model(config: TrainConfig, vec_env: VecEnv, tensorboard_dir: Path | None,
                max_objects: int | None = None) -> BaseAlgorithm:
    """A fresh PPO or SAC model for ``vec_env``; bad ``hyperparams`` raise a ValueError naming them.

    ``max_objects``: the object rows the attention extractor reads (read from
    a fresh env when None). Torch runs on ``torch_threads`` threads from here
    on, so that the initial weights, as the training, do not depend on the
    machine's cores or on ``OMP_NUM_THREADS`` (a Ray task's, say).
    """
    import torch
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(config.torch_threads)
    check_hyperparams(config.algo, config.hyperparams)
    log = str(tensorboard_dir) if tensorboard_dir is not None else None
    kwargs = algorithm_kwargs(config, max_objects)
    try:
        model = algorithm_class(config.algo)("MlpPolicy", vec_env, seed=config.seed, tensorboard_log=log, verbose=0,
                                             **kwargs)
    except (TypeError, ValueError, AssertionError) as error:  # SB3 checks its arguments with assertions
        raise ValueError(f"bad hyperparams for {config.algo.upper()} {dict(config.hyperparams)}: {error}") from None
    if tensorboard_dir is None:
        # without a logger of its own, SB3 makes an empty SB3-<time> folder in the temporary directory
        model.set_logger(Logger(None, []))
    return model


def collection_round(model: BaseAlgorithm) -> tuple[int, str] | None:
    """Environment steps (all envs together) that ``model.learn`` collects at a time, and why; None when
    its rounds end with episodes (SAC's ``train_freq`` in episodes)."""
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    if isinstance(model, OnPolicyAlgorithm):
        return model.n_steps * model.n_envs, f"rollouts of n_steps {model.n_steps} x {model.n_envs} envs"
    frequency = model.train_freq  # type: ignore[attr-defined]
    if frequency.unit != TrainFrequencyUnit.STEP:
        return None
    return frequency.frequency * model.n_envs, f"rounds of train_freq {frequency.frequency} x {model.n_envs} envs"


def planned_timesteps(asked: int, round_steps: int) -> int:
    """The environment steps a run asked for ``asked`` takes: ``model.learn`` finishes the round under way."""
    return math.ceil(asked / round_steps) * round_steps


def _callbacks(config: TrainConfig, out_dir: Path, timesteps: int) -> list[Any]:
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    from agents.training.callbacks import TrainingProgress

    callbacks: list[Any] = []
    if config.progress_bar:
        callbacks.append(TrainingProgress(timesteps))
    if config.checkpoint_freq:
        callbacks.append(CheckpointCallback(
            max(config.checkpoint_freq // config.n_envs, 1), str(out_dir / "checkpoints"), name_prefix=config.algo,
        ))
    if config.eval_freq:
        callbacks.append(EvalCallback(
            VecMonitor(DummyVecEnv([functools.partial(_eval_env, config)])), n_eval_episodes=config.eval_episodes,
            eval_freq=max(config.eval_freq // config.n_envs, 1), best_model_save_path=str(out_dir / "best"),
            log_path=str(out_dir / "eval"), deterministic=True, verbose=0,
        ))
    return callbacks


def versions() -> dict[str, str]:
    """Versions of the libraries a trained model depends on."""
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(), "numpy": numpy.__version__, "torch": torch.__version__,
        "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
    }


def _write_config(path: Path, config: TrainConfig, timesteps: dict[str, int | None]) -> None:
    record = {"train_config": config.to_dict(), "timesteps": timesteps, "versions": versions()}
    path.write_text(json.dumps(record, indent=2) + "\n")


@dataclass
class Trainer:
    """A checked run ready to train: its environments (worker processes) and model are built."""

    config: TrainConfig
    vec_env: VecEnv
    model: BaseAlgorithm
    collection: tuple[int, str] | None
    """Steps collected at a time and why (:func:`collection_round`)."""

    @property
    def timesteps(self) -> int:
        """The environment steps the run takes (at least this many when rounds end with episodes)."""
        asked = self.config.total_timesteps
        return asked if self.collection is None else planned_timesteps(asked, self.collection[0])

    def plan(self) -> str:
        """One line saying how many steps will run, and why when more than asked."""
        asked = self.config.total_timesteps
        if self.collection is None:
            return f"training at least {asked} environment steps (train_freq counts episodes)"
        if self.timesteps == asked:
            return f"training {asked} environment steps"
        return (f"training {self.timesteps} environment steps: {asked} asked, rounded up to whole "
                f"{self.collection[1]} = {self.collection[0]} steps")

    def train(self, out_dir: Path) -> TrainResult:
        """Train, and save the model and exact config into ``out_dir`` (created); closes the environments."""
        out_dir = Path(out_dir)
        config = self.config
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            config_path = out_dir / "config.json"
            _write_config(config_path, config, {"asked": config.total_timesteps, "planned": self.timesteps})
            if config.tensorboard:
                from stable_baselines3.common.logger import configure

                self.model.set_logger(configure(str(out_dir / "tensorboard" / f"{config.algo.upper()}_1"),
                                                ["tensorboard"]))
            start = time.perf_counter()
            self.model.learn(config.total_timesteps, callback=_callbacks(config, out_dir, self.timesteps))
            seconds = time.perf_counter() - start
        finally:
            self.close()
        run = int(self.model.num_timesteps)
        _write_config(config_path, config, {"asked": config.total_timesteps, "planned": self.timesteps, "run": run})
        model_path = out_dir / "model.zip"
        self.model.save(model_path)
        return TrainResult(model_path, config_path, run, seconds, config.total_timesteps)

    def close(self) -> None:
        """Stop the environments' worker processes."""
        self.vec_env.close()


def prepare(config: TrainConfig) -> Trainer:
    """Check ``config`` and build its environments and model; a ValueError names what is wrong.

    Nothing is written: a run that fails here leaves no trace.
    """
    check_env_id(config.env_id)
    check_tensorboard(config)
    check_hyperparams(config.algo, config.hyperparams)
    # a bad env_config (or an observation the policy network cannot read) fails here, not inside a worker
    max_objects: int | None = None
    if config.policy_net == "attention":
        max_objects = attention_objects(config)
    else:
        _train_env(config).close()
    vec_env = make_vec_env(config)
    try:
        model = build_model(config, vec_env, None, max_objects)
    except BaseException:
        vec_env.close()
        raise
    return Trainer(config, vec_env, model, collection_round(model))


def train(config: TrainConfig, out_dir: Path) -> TrainResult:
    """Train ``config`` and save model and exact config into ``out_dir`` (created once ``config`` is checked)."""
    return prepare(config).train(out_dir)


__all__ = ["ALGORITHMS", "FixedSeeds", "algorithm_kwargs", "attention_objects", "SEED_STRIDE", "TrainConfig", "TrainResult", "Trainer", "algorithm_class", "batched",
           "build_model", "check_hyperparams", "collection_round", "make_vec_env", "planned_timesteps", "prepare",
           "train", "valid_hyperparams", "versions"]
