"""``mof sweep``: a hyperparameter sweep of training runs, on worker processes or a Ray cluster."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.catalogue import BACKENDS, PERCEPTIONS, SCENARIO_IDS

DEFAULT_PARALLEL = 2
"""Trials run at once unless ``--parallel`` says otherwise."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subcommand to the ``mof`` parser."""
    from agents.cli.train import env_id
    from agents.training.sweep import KINDS, METRICS, SAMPLERS

    parser = subparsers.add_parser(
        "sweep",
        help="a hyperparameter sweep: training runs with settings drawn by Optuna, on processes or Ray",
        description=(
            "Train one agent per trial, each with the base settings (--config and the options below) and the "
            "trial's values of the search space (--space) drawn by Optuna, its worlds stepped in batches as mof "
            "train does; score its final model on validation episodes. Trials run in rounds of --parallel, "
            "their results told to Optuna in trial order, so a sweep's trials depend on its settings and --seed "
            "only, not on the backend. OUT receives trial_NNN/ (model.zip, config.json) per trial and "
            "sweep.json (the settings, every trial, the best); the table of trials is printed at the end."
        ),
    )
    parser.add_argument("--out", type=Path, required=True, help="output directory (required)")
    parser.add_argument("--space", type=Path, required=True, metavar="FILE",
                        help="a JSON object of setting: {KIND: [...]} with KIND one of "
                             f"{', '.join(KINDS)}; a setting is a TrainConfig field or a path into hyperparams or "
                             'env_config, e.g. {"hyperparams.learning_rate": {"log_uniform": [1e-5, 1e-3]}} '
                             "(required)")
    parser.add_argument("--config", type=Path,
                        help="a JSON file of the TrainConfig fields every trial starts from, e.g. a run's "
                             "config.json (default: mof train's defaults)")
    parser.add_argument("--env", dest="env_id", type=env_id, metavar="ID",
                        help=f"registered environment id, or a scenario name of {sorted(SCENARIO_IDS)} "
                             "(default: that of --config, else mof train's)")
    parser.add_argument("--perception", choices=PERCEPTIONS,
                        help="what the agents observe (default: that of --config, else mof train's)")
    parser.add_argument("--timesteps", dest="total_timesteps", type=int, metavar="N",
                        help="environment steps per trial (default: that of --config, else mof train's)")
    parser.add_argument("--n-envs", type=int, metavar="N",
                        help="worlds each trial trains on, as one batch (default: that of --config, else mof "
                             "train's)")
    parser.add_argument("--trials", type=int, default=8, metavar="N", help="trials to run (default: %(default)s)")
    parser.add_argument("--parallel", type=int, default=DEFAULT_PARALLEL, metavar="N",
                        help="trials run at once: worker processes, or Ray tasks (default: %(default)s)")
    parser.add_argument("--metric", choices=METRICS, default="success",
                        help="what a trial is scored by on its validation episodes (default: %(default)s)")
    parser.add_argument("--eval-episodes", type=int, default=20, metavar="N",
                        help="validation episodes each trial's model is scored on (default: %(default)s)")
    parser.add_argument("--sampler", choices=SAMPLERS, default="tpe",
                        help="Optuna's sampler: tpe (tree-structured Parzen estimator) or random "
                             "(default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, metavar="N",
                        help="seed of the sampler's draws; each trial's training seed is its config's "
                             "(default: %(default)s)")
    parser.add_argument("--backend", choices=BACKENDS, default="process",
                        help="process: worker processes on this machine; ray: a Ray task per trial, of as many "
                             "CPUs as its training's workers, spread over the nodes of the cluster at "
                             "--ray-address, else at RAY_ADDRESS, else of a local one (default: %(default)s)")
    parser.add_argument("--ray-address", metavar="ADDRESS",
                        help="the Ray cluster of --backend ray (HOST:PORT as `ray start --head` printed it, or "
                             "auto); every node needs this project installed (default: RAY_ADDRESS, else a local "
                             "cluster)")
    parser.set_defaults(handler=run)


def base_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The TrainConfig fields every trial starts from: --config with the command line's options over them."""
    from agents.cli.train import config_file

    values = config_file(args.config) if args.config is not None else {}
    options = ("env_id", "perception", "total_timesteps", "n_envs")
    return values | {k: getattr(args, k) for k in options if getattr(args, k) is not None}


def _report(record: dict[str, Any]) -> None:
    print(f"trial {record['trial']}: success {record['success']:.2f}, reward {record['reward']:.2f}, "
          f"{record['train_seconds']:.0f} s training ({record['steps_per_second']:.0f} env steps/s), "
          f"{json.dumps(record['values'])}", flush=True)


def run(args: argparse.Namespace) -> int:
    """Check the sweep, run its trials, print the table and the best trial."""
    from agents.cli import fail, json_object_file
    from agents.training.sweep import SweepConfig, prepare_sweep, table

    try:
        if args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {str(args.out)!r} is a file, not a directory")
        config = SweepConfig(space=json_object_file(args.space, "--space", "search space"), base=base_settings(args), trials=args.trials,
                             parallel=args.parallel, metric=args.metric, eval_episodes=args.eval_episodes,
                             sampler=args.sampler, seed=args.seed, backend=args.backend,
                             ray_address=args.ray_address)
        sweep = prepare_sweep(config)
    except (ValueError, TypeError, OSError) as error:
        return fail("sweep", error)
    try:
        records = sweep.run(args.out, report=_report)
    except ValueError as error:  # a drawn value the run refuses, a Ray node without the project
        return fail("sweep", error)
    print(table(records, config.metric), end="")
    best = sweep.best()
    print(f"best: trial {best['trial']} ({config.metric} {best[config.metric]:.2f}): {best['model']}")
    print(f"sweep: {args.out / 'sweep.json'}")
    return 0


__all__ = ["base_settings", "register", "run"]
