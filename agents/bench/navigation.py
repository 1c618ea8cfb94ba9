"""``mof bench navigation``: scenarios x policies x perception over fixed test seeds, in parallel workers.

Results go to ``--out``: ``episodes.csv`` (one row per episode),
``summary.csv`` / ``summary.json`` (per cell, values with 95 % CIs),
``table.md`` and ``success.png``. The ``mof bench`` command adds this
sub-command by calling :func:`register_navigation`; the heavy imports wait
for the handler.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from agents.catalogue import (BACKENDS, DEFAULT_POLICIES, DEFAULT_SCENARIOS, NAVIGATION_SCENES, PERCEPTIONS,
                              POLICY_NAMES, SCENARIO_ALIASES, SCENARIO_IDS)
from agents.cli import json_object_arg, scenario_arg

if TYPE_CHECKING:
    from agents.bench.navigation_runner import NavigationBenchConfig

DEFAULT_OUT = Path("mof_bench_out") / "navigation"
"""Where results go without ``--out`` (beside ``mof bench detector``'s ``mof_bench_out/detector``)."""


def _names(valid: Sequence[str], resolve: Callable[[str], str] = str) -> Callable[[str], tuple[str, ...]]:
    """An argparse ``type`` for a comma-separated list of ``valid`` names (each through ``resolve``)."""
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(resolve(part.strip()) for part in text.split(",") if part.strip())
        unknown = [n for n in names if n not in valid]
        if unknown or not names:
            raise argparse.ArgumentTypeError(f"unknown {unknown} in {text!r}; choose from {list(valid)}")
        return names

    return parse


def _model(text: str) -> tuple[str, str]:
    scenario, sep, path = text.partition("=")
    if not sep or not path:
        raise argparse.ArgumentTypeError(f"expected SCENARIO=PATH, got {text!r}")
    return scenario_arg(scenario), path


def _scenario_params(text: str) -> tuple[str, dict]:
    scenario, sep, values = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected SCENARIO=JSON, got {text!r}")
    return scenario_arg(scenario), json_object_arg(values)


def register_navigation(bench_subparsers: argparse._SubParsersAction) -> None:
    """Add ``navigation`` to the ``mof bench`` sub-commands."""
    parser = bench_subparsers.add_parser(
        "navigation",
        help="success, why episodes failed, time, clearance and social measures of every policy in every scenario, "
             "with 95%% intervals",
        description=(
            "Run scenarios x policies x perception (detector / oracle) over fixed test seeds in parallel "
            "workers; write episodes.csv, summary.csv, summary.json, table.md and success.png into --out. "
            "Every failed episode is classified (hit_moving, hit_still, wall, stuck, timeout); the social "
            "measures are personal-space intrusions, path irregularity and jerk. "
            "Rates get Wilson intervals, means percentile bootstrap intervals (95 %)."
        ),
    )
    aliases = ", ".join(f"{a} = {n}" for a, n in SCENARIO_ALIASES.items())
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help="output directory (default: %(default)s)")
    parser.add_argument("--scenarios", type=_names(list(SCENARIO_IDS), scenario_arg), default=DEFAULT_SCENARIOS,
                        metavar="NAMES", help=f"comma-separated, of {list(SCENARIO_IDS)} (aliases: {aliases}; "
                                              f"default: {','.join(DEFAULT_SCENARIOS)})")
    parser.add_argument("--policies", type=_names(POLICY_NAMES), default=DEFAULT_POLICIES, metavar="NAMES",
                        help=f"comma-separated, of {list(POLICY_NAMES)} (default: {','.join(DEFAULT_POLICIES)})")
    parser.add_argument("--perceptions", type=_names(PERCEPTIONS), default=PERCEPTIONS, metavar="NAMES",
                        help=f"comma-separated, of {list(PERCEPTIONS)} (default: {','.join(PERCEPTIONS)})")
    parser.add_argument("--scenes", type=_names(NAVIGATION_SCENES), default=("default",), metavar="NAMES",
                        help=f"comma-separated, of {list(NAVIGATION_SCENES)}: each scenario with its own walkers "
                             "and lidar, or with discs or persons on legs and the clean or the realistic lidar, "
                             "side by side in one table (a scenario whose walkers are persons only skips the "
                             "disc scenes; default: default)")
    parser.add_argument("--scenario-params", dest="scenario_params", type=_scenario_params, action="append",
                        default=[], metavar="SCENARIO=JSON",
                        help="scenario parameters of one of the --scenarios, as gym.make's scenario_params "
                             "(repeatable; e.g. crowdnav_circle='{\"n_humans\": 10}'; default: none)")
    parser.add_argument("--episodes", type=int, default=500, metavar="N",
                        help="test episodes per cell (default: %(default)s)")
    parser.add_argument("--seed-offset", type=int, default=0, metavar="N",
                        help="start this far into the test seed range (default: %(default)s)")
    parser.add_argument("--workers", type=int, default=2, metavar="N",
                        help="worker processes, or the CPUs of the local Ray cluster that --backend ray starts when "
                             "given no cluster (a cluster it connects to runs on all of its CPUs; "
                             "default: %(default)s)")
    parser.add_argument("--chunk", type=int, default=25, metavar="N",
                        help="episodes per task sent to a worker (default: %(default)s)")
    parser.add_argument("--backend", choices=BACKENDS, default="process",
                        help="process: a local process pool; ray: Ray tasks spread over the nodes of the cluster "
                             "at --ray-address, else at RAY_ADDRESS, else of a local one started for the run "
                             "(default: %(default)s)")
    parser.add_argument("--ray-address", dest="ray_address", metavar="ADDRESS",
                        help="the Ray cluster of --backend ray, as `ray start --head` printed it (HOST:PORT), or "
                             "auto for the one this machine belongs to; every node needs this project installed "
                             "(default: RAY_ADDRESS, else a local cluster of --workers CPUs)")
    parser.add_argument("--model", dest="models", type=_model, action="append", default=[], metavar="SCENARIO=PATH",
                        help="learned model for the ppo cells of SCENARIO (repeatable; default: the shipped ones)")
    parser.add_argument("--allow-env-mismatch", action="store_true",
                        help="run a --model trained on another environment than its scenario's, with a warning "
                             "(default: refuse)")
    parser.add_argument("--no-plots", dest="plots", action="store_false", help="skip success.png (default: plot)")
    parser.add_argument("--no-progress", dest="progress", action="store_false",
                        help="show no progress (default: a bar on a terminal, a line per tenth of the run otherwise)")
    parser.set_defaults(handler=run_command)


def _config(args: argparse.Namespace) -> tuple[NavigationBenchConfig, list[str]]:
    """The benchmark ``args`` ask for, and warnings; a ValueError on bad input."""
    from agents.bench.navigation_runner import NavigationBenchConfig
    from agents.envs import make_env
    from agents.policies.learned import checked_model

    config = NavigationBenchConfig(
        scenarios=args.scenarios, policies=args.policies, perceptions=args.perceptions, episodes=args.episodes,
        seed_offset=args.seed_offset, workers=args.workers, chunk=args.chunk, backend=args.backend,
        ray_address=args.ray_address,
        models=dict(args.models), scenes=args.scenes, scenario_params=dict(args.scenario_params),
    )
    for scenario, params in config.scenario_params.items():  # bad parameters fail here, naming the field
        make_env(SCENARIO_IDS[scenario], "oracle", {"scenario_params": params}).close()
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out {str(args.out)!r} is a file, not a directory")
    if config.models and "ppo" not in config.policies:
        raise ValueError(f"--model is for the ppo cells, and --policies {','.join(config.policies)} has none")
    warnings = []
    for scenario, path in config.models.items():
        _, warning = checked_model(scenario, path, args.allow_env_mismatch)
        warnings += [warning] if warning else []
    return config, warnings


def run_command(args: argparse.Namespace) -> int:
    """Run the benchmark and print the Markdown table."""
    from agents.bench.navigation_report import write_outputs
    from agents.bench.navigation_runner import run_benchmark
    from agents.cli import fail
    from agents.seeds import test_seeds

    try:
        config, warnings = _config(args)
    except (ValueError, TypeError, OSError) as error:
        return fail("bench navigation", error)
    _, skipped = config.cells()
    for note in [*warnings, *(f"skipped {s}" for s in skipped)]:
        print(note, file=sys.stderr)
    try:
        records, seconds = run_benchmark(config, progress=args.progress)
    except (ValueError, ConnectionError) as error:  # no Ray, no cluster at the address, a node without the project
        return fail("bench navigation", error)
    meta = {"config": asdict(config), "wall_time_s": seconds, "skipped": skipped,
            "seeds": f"test seeds {test_seeds(1, config.seed_offset)[0]} .. +{config.episodes - 1}"}
    write_outputs(args.out, records, meta, plots=args.plots)
    print((args.out / "table.md").read_text(), end="")
    print(f"{len(records)} episodes in {seconds:.1f} s wall time; results in {args.out}")
    return 0


register = register_navigation
"""The ``mof bench`` module protocol's name for :func:`register_navigation`."""

__all__ = ["DEFAULT_OUT", "register", "register_navigation", "run_command"]
