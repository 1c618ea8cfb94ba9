"""``mof train``: train a PPO or SAC agent on one environment and save the model with its exact config."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.catalogue import ALGORITHMS, PERCEPTIONS, SCENARIO_ALIASES, SCENARIO_IDS
from agents.cli import json_object_arg
from agents.training.config import DEFAULTS, POLICY_NETS

CONFIG_KEYS = ("algo", "env_id", "perception", "total_timesteps", "n_envs", "workers", "vector_env", "seed", "eval_freq", "eval_episodes",
               "checkpoint_freq", "tensorboard", "progress_bar", "hyperparams", "env_config", "residual", "policy_net")
"""TrainConfig fields the command line sets (over those of --config)."""


def env_id(text: str) -> str:
    """A registered environment id; a scenario name (``crossing``, ``crowd``, ...) stands for its environment."""
    return SCENARIO_IDS.get(SCENARIO_ALIASES.get(text, text), text)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``train`` subcommand to the ``mof`` parser."""
    parser = subparsers.add_parser(
        "train",
        help="train a PPO or SAC agent (Stable-Baselines3)",
        description=(
            "Train a Stable-Baselines3 agent on a registered environment, its worlds stepped as one batch "
            "(or a batch per worker process, --workers), with evaluation on fixed validation seeds, checkpoints and progress on standard error. "
            "The settings are checked before anything is written; then OUT receives model.zip, config.json "
            "(the exact settings, the steps asked and run, and library versions), best/, eval/, "
            "checkpoints/ and, with --tensorboard, tensorboard/. Options given on the command line "
            "override those of --config."
        ),
    )
    d = DEFAULTS
    parser.add_argument("--out", type=Path, required=True, help="output directory (required)")
    parser.add_argument("--config", type=Path,
                        help="a JSON file of TrainConfig fields, e.g. a run's config.json (default: none)")
    parser.add_argument("--algo", choices=ALGORITHMS, help=f"the algorithm (default: {d.algo})")
    parser.add_argument("--env", dest="env_id", type=env_id, metavar="ID",
                        help=f"registered environment id, or a scenario name of {sorted(SCENARIO_IDS)} "
                             f"(default: {d.env_id})")
    parser.add_argument("--perception", choices=PERCEPTIONS,
                        help=f"what the agent observes: the detector's objects or the true states "
                             f"(default: {d.perception})")
    parser.add_argument("--timesteps", dest="total_timesteps", type=int, metavar="N",
                        help="environment steps to train for; PPO runs whole rollouts (n_steps x n-envs), so a "
                             "count that is not a multiple is rounded up, and the count is printed before "
                             f"training (default: {d.total_timesteps})")
    parser.add_argument("--n-envs", type=int, metavar="N",
                        help="worlds trained on at once, stepped as one batch (or split over --workers); PPO's "
                             f"rollouts hold n_steps x N steps (default: {d.n_envs})")
    parser.add_argument("--workers", type=int, metavar="K",
                        help="worker processes, each stepping its share of the N worlds as a batch: one per core "
                             f"helps (default: {d.workers}, all in the training process)")
    parser.add_argument("--single-envs", dest="vector_env", action="store_const", const=False,
                        help="step each env alone, one spawned process per env when N > 1, as before batches "
                             "(residual agents always do; default: batches)")
    parser.add_argument("--seed", type=int, metavar="N",
                        help=f"seed of the network's initialisation and of the training episodes (default: {d.seed})")
    parser.add_argument("--eval-freq", type=int, metavar="STEPS",
                        help=f"environment steps between evaluations, 0 for none (default: {d.eval_freq})")
    parser.add_argument("--eval-episodes", type=int, metavar="N",
                        help=f"validation episodes per evaluation (default: {d.eval_episodes})")
    parser.add_argument("--checkpoint-freq", type=int, metavar="STEPS",
                        help=f"environment steps between checkpoints, 0 for none (default: {d.checkpoint_freq})")
    parser.add_argument("--tensorboard", action="store_const", const=True,
                        help="write TensorBoard logs into OUT/tensorboard; needs the tensorboard package "
                             "(default: off)")
    parser.add_argument("--no-progress", dest="progress_bar", action="store_const", const=False,
                        help="show no progress (default: a bar on a terminal, a line per tenth of the run otherwise)")
    parser.add_argument("--hyperparams", type=json_object_arg, metavar="JSON",
                        help='algorithm keywords as a JSON object, e.g. \'{"n_steps": 512}\' '
                             "(default: {}, Stable-Baselines3's defaults)")
    parser.add_argument("--env-config", type=json_object_arg, metavar="JSON",
                        help="gym.make keywords (EnvConfig fields) as a JSON object (default: {})")
    parser.add_argument("--residual", type=float, metavar="SCALE",
                        help="train a residual agent correcting the flow-field action by up to SCALE (0-2] of its "
                             f"range (default: {d.residual}, an agent acting alone)")
    parser.add_argument("--policy-net", choices=POLICY_NETS,
                        help="how the policy reads the observation: mlp, a plain MLP over it; attention, attention "
                             "over the detected objects (as SARL's) with the goal and velocity, then the MLP; "
                             "attention needs the flat detected or oracle observation, not lidar or dict "
                             f"(default: {d.policy_net})")
    parser.set_defaults(handler=run)


def config_file(path: Path) -> dict[str, Any]:
    """The TrainConfig fields of a JSON file: a run's config.json or a plain object of fields."""
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"--config {str(path)!r} is not valid JSON: {error}") from None
    fields = data.get("train_config", data) if isinstance(data, dict) else data
    if not isinstance(fields, dict):
        raise ValueError(f"--config {str(path)!r} must hold a JSON object of TrainConfig fields")
    return dict(fields)


def config_values(args: argparse.Namespace) -> dict[str, Any]:
    """TrainConfig fields from --config with the command line's options over them."""
    values = config_file(args.config) if args.config is not None else {}
    values.update({k: getattr(args, k) for k in CONFIG_KEYS if getattr(args, k) is not None})
    return values


def run(args: argparse.Namespace) -> int:
    """Check the settings, say how many steps will run, train, and print where the model went."""
    from agents.cli import fail
    from agents.training.config import TrainConfig

    try:
        if args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {str(args.out)!r} is a file, not a directory")
        config = TrainConfig.from_dict(config_values(args))
        from agents.training.runs import prepare

        trainer = prepare(config)
    except (ValueError, TypeError, OSError) as error:
        return fail("train", error)
    print(trainer.plan(), flush=True)
    result = trainer.train(args.out)
    print(f"model: {result.model_path}")
    print(f"config: {result.config_path}")
    print(f"{result.timesteps} steps ({result.asked} asked) in {result.seconds:.1f} s "
          f"({result.steps_per_second:.0f} env steps/s)")
    return 0


__all__ = ["CONFIG_KEYS", "config_file", "config_values", "env_id", "register", "run"]
