"""The settings of one training run (kept free of heavy imports, so ``mof train --help`` can show the defaults)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any, Mapping

from agents.catalogue import ALGORITHMS, PERCEPTIONS, Perception
from detector.validation import check_bool, check_choice, check_int, check_number, from_mapping

POLICY_NETS = ("mlp", "attention")
"""Networks a run's policy reads its observation with: ``mlp``, Stable-Baselines3's own on the flat observation;
``attention``, :class:`agents.policies.attention.CrowdAttention` over the object rows, then the same MLP."""

SEED_STRIDE = 1000
"""Training env ``i`` of a run with seed ``s`` first resets with seed ``TRAIN_START + s * SEED_STRIDE + i``."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run; ``hyperparams`` go to the algorithm's constructor (e.g. ``{"n_steps": 512}``)."""

    algo: str = "ppo"
    env_id: str = "mof_env/Crossing-v0"
    perception: Perception = "detector"
    """``detector``: the agent observes detected objects; ``oracle``: true obstacle states."""
    env_config: Mapping[str, Any] = field(default_factory=dict)
    """Extra ``gym.make`` keywords (fields of ``mof_env.EnvConfig``)."""
    total_timesteps: int = 200_000
    """Environment steps asked for; training runs whole rollouts, so it may run a few more (see ``runs``)."""
    n_envs: int = 2
    """Worlds trained on at once (SB3's ``n_envs``: PPO's rollouts hold ``n_steps`` x ``n_envs`` steps)."""
    workers: int = 1
    """Processes the worlds are stepped in, each holding a batch of them (1: all in the training process)."""
    vector_env: bool = True
    """Step the worlds in batches (:mod:`mof_env.vector_env`); False: each env alone, one spawned process per
    env when more than one (SB3's ``SubprocVecEnv``), as residual agents and ids without a vector entry point
    always are."""
    seed: int = 0
    eval_freq: int = 20_000
    """Environment steps (all envs together) between evaluations; 0: no evaluation."""
    eval_episodes: int = 20
    checkpoint_freq: int = 50_000
    """Environment steps between checkpoints; 0: none."""
    tensorboard: bool = False
    progress_bar: bool = True
    hyperparams: Mapping[str, Any] = field(default_factory=dict)
    torch_threads: int = 1
    residual: float = 0.0
    """Above 0, a residual agent: it corrects the flow-field action by up to this share (at most 2) of the
    action range (:mod:`agents.policies.residual`); 0 trains an agent that acts alone."""
    policy_net: str = "mlp"
    """One of :data:`POLICY_NETS`; ``attention`` needs the flat ``detected`` or ``oracle`` observation."""

    def __post_init__(self) -> None:
        check_choice("algo", self.algo, ALGORITHMS)
        if not isinstance(self.env_id, str) or not self.env_id:
            raise TypeError(f"env_id must be a registered environment id, got {self.env_id!r}")
        check_choice("perception", self.perception, PERCEPTIONS)
        for name in ("env_config", "hyperparams"):
            if not isinstance(getattr(self, name), Mapping):
                raise TypeError(f"{name} must be a mapping, got {type(getattr(self, name)).__name__}")
        check_int("total_timesteps", self.total_timesteps, 1, 10**10)
        check_int("n_envs", self.n_envs, 1, SEED_STRIDE)
        check_int("workers", self.workers, 1, self.n_envs)
        check_bool("vector_env", self.vector_env)
        check_int("seed", self.seed, 0, 10**6)
        check_int("eval_freq", self.eval_freq, 0, 10**10)
        check_int("eval_episodes", self.eval_episodes, 1, 10_000)
        check_int("checkpoint_freq", self.checkpoint_freq, 0, 10**10)
        check_bool("tensorboard", self.tensorboard)
        check_bool("progress_bar", self.progress_bar)
        check_int("torch_threads", self.torch_threads, 1, 256)
        check_number("residual", self.residual, 0.0, 2.0)
        check_choice("policy_net", self.policy_net, POLICY_NETS)
        if self.workers > 1 and (not self.vector_env or self.residual):
            raise ValueError(f"workers ({self.workers}) hold batches of worlds: they need vector_env True and no "
                             "residual (without batches, n_envs > 1 runs one process per env)")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TrainConfig:
        """From a mapping; unknown keys raise an error listing the valid ones."""
        return from_mapping(cls, values)

    def replace(self, **changes: Any) -> TrainConfig:
        return TrainConfig.from_dict(self.to_dict() | changes)

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))


DEFAULTS = TrainConfig()
"""The settings of a run that sets none."""

__all__ = ["ALGORITHMS", "DEFAULTS", "POLICY_NETS", "SEED_STRIDE", "TrainConfig"]
