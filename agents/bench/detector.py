"""``mof bench detector``: the paper's evaluation cases, simulated and scored per source and configuration.

Every case of the paper's evaluation (``mof_env.paper_cases``) runs in the
pymunk world over a few seeds; the lidar and depth-camera frames go through
one bank each and both through the confidence enhancer, once per
configuration (the paper-faithful presets, the project's defaults, and any
configuration a user passes), so all configurations see the same frames;
each case runs with the paper's disc and with a person on two legs, seen by
the clean and by the realistic lidar (``--scene``), side by side in one table.
Results: a CSV and JSON of every metric, a Markdown table, velocity plots per
case family and a summary figure; optionally the resource figures of the
paper (resident memory, CPU share, output rate) for the three nodes.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from agents.catalogue import SCENE_NAMES

if TYPE_CHECKING:
    import numpy as np

    from agents.bench.detector_cases import Case

ConfigSet = dict[str, "BankConfig"]
"""Bank settings per source (``lidar``, ``camera``)."""
BUILT_IN = ("paper", "default")
DEFAULT_SEEDS = 5
DEFAULT_OUT = Path("mof_bench_out") / "detector"
"""Where results go without ``--out`` (beside ``mof bench navigation``'s ``mof_bench_out/navigation``); the
committed results are made with ``--out benchmarks/results``."""
SPINNING_OUT = Path("mof_bench_out") / "detector_spinning"
"""Where results with ``--spinning-lidar`` go without ``--out``."""
PARTIAL_DIR = "partial"
"""Where runs of a subset go by default (inside the full results' folder), so that they never overwrite them."""
CONFIG_FILE_KEYS = ("base", "lidar", "camera")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``detector`` to the ``mof bench`` sub-commands."""
    parser = subparsers.add_parser(
        "detector",
        help="score the detector on the paper's evaluation cases in the simulator",
        description=(
            "Simulate every case of the paper's evaluation (toward/away, meeting/overtaking, crossing at "
            "1-4 m, diagonal, arc, moving sensors, sudden changes; 0.5, 1 and 2 m/s) with the lidar and the "
            "depth camera, run each through its bank and both through the confidence enhancer, and score "
            "detection rate, false reports, centre position, velocity and heading errors and latency "
            "against the truth, for each configuration side by side."
        ),
    )
    parser.add_argument(
        "--config", dest="configs", action="append", default=[], metavar="paper|default|FILE.json",
        help=(
            "a configuration to score (repeatable; default: paper and default). FILE.json holds "
            "{\"base\": \"default\"|\"paper\", \"lidar\": {BankConfig fields}, \"camera\": {...}} or a flat "
            "object of BankConfig fields for both sources, applied over the base presets (default: the "
            "project's defaults); the table names it after the file"
        ),
    )
    parser.add_argument("--seeds", type=_positive_int, default=None, metavar="N",
                        help=f"seeds per case (default: {DEFAULT_SEEDS}; with --quick: 1)")
    parser.add_argument(
        "--case", dest="cases", action="append", default=[], metavar="NAME",
        help="run only these cases (repeatable; a family such as 'crossing' or a name such as 'crossing_1m_2.0'; "
             "default: every case)",
    )
    parser.add_argument(
        "--scene", dest="scenes", action="append", default=[], choices=SCENE_NAMES, metavar="SCENE",
        help=f"run the cases in these scenes only (repeatable; {', '.join(SCENE_NAMES)}: the paper's disc or a person "
             "on two legs, the clean or the realistic lidar; default: all four)",
    )
    parser.add_argument("--quick", action="store_true", help="a fast subset: four cases, one seed, no resource figures")
    parser.add_argument(
        "--workers", type=_positive_int, default=min(2, os.cpu_count() or 1), metavar="N",
        help="worker processes (default: %(default)s)",
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR",
        help=(
            f"results directory (default: {DEFAULT_OUT}, with --spinning-lidar {SPINNING_OUT}; "
            f"with --quick or --case: its {PARTIAL_DIR}/)"
        ),
    )
    parser.add_argument(
        "--spinning-lidar", action="store_true",
        help="sweep the lidar's beams over each turn (11 Hz) instead of taking them at once, as a spinning lidar does "
             "(default: all at once)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the figures (default: draw them)")
    parser.add_argument(
        "--resources", choices=("auto", "yes", "no"), default="auto",
        help="measure memory, CPU share and output rate of the nodes (auto: yes unless --quick; default: %(default)s)",
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``mof bench detector``; returns the exit status (2 on bad input, with the reason on stderr)."""
    from agents.bench.detector_cases import select_cases
    from agents.cli import fail

    try:
        configs = load_configs(args.configs or list(BUILT_IN))
        cases = select_cases(args.cases or None, args.quick, args.scenes or SCENE_NAMES)
    except (ValueError, TypeError, OSError) as err:
        return fail("bench detector", err)
    seeds = args.seeds or (1 if args.quick else DEFAULT_SEEDS)
    out = output_dir(args)
    if out.exists() and not out.is_dir():
        return fail("bench detector", f"--out {str(out)!r} is a file, not a directory")
    measure = args.resources == "yes" or (args.resources == "auto" and not args.quick)
    command = command_line(args, seeds, out)
    report = run_benchmark(
        cases, configs, seeds=seeds, workers=args.workers, resources=measure, progress=True,
        spinning=args.spinning_lidar,
    )
    try:
        written = write_results(report, out, plots=not args.no_plots, command=command)
    except OSError as err:
        return fail("bench detector", f"cannot write the results to {str(out)!r}: {err}")
    from agents.bench.detector_report import summary_lines

    print("\n".join(summary_lines(report)))
    print("written: " + ", ".join(str(p) for p in written))
    return 0


def output_dir(args: argparse.Namespace) -> Path:
    """``--out``, else the default folder of this kind of run (a subset's inside the full results' folder)."""
    if args.out is not None:
        return args.out
    full = SPINNING_OUT if args.spinning_lidar else DEFAULT_OUT
    return full / PARTIAL_DIR if args.quick or args.cases else full


def command_line(args: argparse.Namespace, seeds: int, out: Path) -> str:
    """The command that makes these results again (worker count left out: it does not change them)."""
    parts = ["mof", "bench", "detector"]
    parts += ["--quick"] if args.quick else []
    parts += ["--seeds", str(seeds)]
    for case in args.cases:
        parts += ["--case", case]
    for scene in getattr(args, "scenes", []):
        parts += ["--scene", scene]
    for config in args.configs:
        parts += ["--config", config]
    parts += ["--spinning-lidar"] if args.spinning_lidar else []
    parts += ["--out", str(out)]
    parts += ["--no-plots"] if args.no_plots else []
    parts += [f"--resources={args.resources}"] if args.resources != "auto" else []
    return " ".join(shlex.quote(p) for p in parts)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


# --------------------------------------------------------------- configurations
def load_configs(choices: Sequence[str]) -> dict[str, ConfigSet]:
    """Configurations by label from ``--config`` values (``paper``, ``default`` or JSON files)."""
    out: dict[str, ConfigSet] = {}
    for choice in choices:
        if choice in BUILT_IN:
            label, configs = choice, preset_configs(choice)
        elif Path(choice).suffix.lower() == ".json":
            label, configs = Path(choice).stem, config_from_file(Path(choice))
        else:
            raise ValueError(f"--config must be one of {list(BUILT_IN)} or a .json file, got {choice!r}")
        if label in out:
            raise ValueError(f"--config: two configurations are named {label!r}; rename one of the files")
        out[label] = configs
    return out


def preset_configs(name: str) -> ConfigSet:
    """The paper's Table 1 (``paper``) or the project's defaults (``default``) per source."""
    from detector import BankConfig

    if name == "paper":
        return {"lidar": BankConfig.paper_laserscan(), "camera": BankConfig.paper_pointcloud()}
    if name == "default":
        return {"lidar": BankConfig.lidar(), "camera": BankConfig.camera()}
    raise ValueError(f"unknown preset {name!r}; valid: {list(BUILT_IN)}")


def config_from_file(path: Path) -> ConfigSet:
    """Per-source settings from a JSON file (see ``--config``); unknown keys raise an error listing valid ones."""
    try:
        values = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"--config file {str(path)!r} is not valid JSON: {err}") from None
    if not isinstance(values, dict):
        raise ValueError(f"--config file {str(path)!r} must hold a JSON object, got {type(values).__name__}")
    return config_from_mapping(values, where=f"--config file {str(path)!r}")


def config_from_mapping(values: Mapping[str, Any], where: str = "config") -> ConfigSet:
    """Per-source settings from ``{"base", "lidar", "camera"}`` or a flat mapping of BankConfig fields."""
    nested = [k for k in values if k in CONFIG_FILE_KEYS]
    if nested and len(nested) != len(values):
        others = sorted(set(values) - set(CONFIG_FILE_KEYS))
        raise ValueError(
            f"{where}: give either {list(CONFIG_FILE_KEYS)} or flat BankConfig fields, not both (also found {others})"
        )
    base = values.get("base", "default")
    if base not in BUILT_IN:
        raise ValueError(f"{where}: 'base' must be one of {list(BUILT_IN)}, got {base!r}")
    configs = preset_configs(base)
    for source in configs:
        fields = values.get(source, {}) if nested else values
        if not isinstance(fields, Mapping):
            raise ValueError(f"{where}: {source!r} must be an object of BankConfig fields, got {type(fields).__name__}")
        configs[source] = configs[source].replace(**fields)
    return configs


# ------------------------------------------------------------------------ runs
@dataclass(frozen=True)
class BenchReport:
    """Everything one benchmark run measured."""

    cases: list[Case]
    configs: dict[str, ConfigSet]
    seeds: int
    records: dict[str, dict[str, dict[str, list[np.ndarray]]]]
    """records[case][config][stream]: one record array per seed."""
    rows: list[dict[str, Any]]
    """One row of metrics per case, stream and configuration."""
    resources: list[dict[str, Any]] | None
    wall_time: float


def run_benchmark(
    cases: Sequence[Case], configs: Mapping[str, ConfigSet], *, seeds: int = DEFAULT_SEEDS,
    workers: int = 1, resources: bool = False, progress: bool = False, spinning: bool = False,
) -> BenchReport:
    """Simulate every case with every seed, score every configuration, and (optionally) measure the nodes.

    With ``spinning`` the lidar sweeps its beams over each turn. The resource
    figures use the ``default`` configuration when given, else the first one.
    """
    from agents.bench.detector_scoring import STREAMS, summarize
    from agents.training.progress import Progress

    started = time.perf_counter()
    tasks = [(case, seed, dict(configs), spinning) for case in cases for seed in range(seeds)]
    records: dict[str, dict[str, dict[str, list]]] = {
        c.name: {label: {s: [None] * seeds for s in STREAMS} for label in configs} for c in cases
    }
    with Progress(len(tasks), "run", "detector benchmark", enabled=progress) as bar:
        for case_name, seed, by_config in _map(score_case, tasks, workers):
            for label, streams in by_config.items():
                for stream, array in streams.items():
                    records[case_name][label][stream][seed] = array
            bar.update(1)
    rows = [
        {"case": case.name, "family": case.family, "speed": case.speed, "scene": case.scene, "stream": stream,
         "config": label}
        | summarize(records[case.name][label][stream])
        for case in cases for stream in STREAMS for label in configs
    ]
    measured = None
    if resources:
        from agents.bench.detector_resources import measure_nodes

        measured = measure_nodes(configs["default"] if "default" in configs else next(iter(configs.values())))
    return BenchReport(list(cases), dict(configs), seeds, records, rows, measured, time.perf_counter() - started)


def score_case(
    task: tuple[Case, int, Mapping[str, ConfigSet], bool],
) -> tuple[str, int, dict[str, dict[str, np.ndarray]]]:
    """Simulate one case with one seed (a spinning lidar or not) and score every configuration on the same frames."""
    from agents.bench.detector_scoring import StreamScorer
    from agents.bench.detector_cases import Scene

    case, seed, configs, spinning = task
    scene = Scene(case, seed, spinning)
    geometry = scene.sensor_geometry()
    scorers = {label: StreamScorer(c, geometry, scene.radius) for label, c in configs.items()}
    for frame in scene.frames():
        for scorer in scorers.values():
            scorer.add(frame.source, frame.stamp, frame.data, frame.poses, frame.position, frame.velocity, frame.visible)
    return case.name, seed, {label: s.result() for label, s in scorers.items()}


def _map(fn, tasks: list, workers: int):
    """``fn`` over ``tasks``, in worker processes when ``workers`` > 1 (results in any order)."""
    if workers <= 1 or len(tasks) <= 1:
        yield from map(fn, tasks)
        return
    # Longest runs first, so that no worker is left with one long run at the end.
    order = sorted(tasks, key=lambda t: t[0].speed)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield from pool.map(fn, order, chunksize=1)


def write_results(report: BenchReport, out: Path, *, plots: bool = True, command: str | None = None) -> list[Path]:
    """Write the CSV, JSON and Markdown tables (and figures) into ``out``; returns the files written."""
    from agents.bench import detector_report as rep

    out.mkdir(parents=True, exist_ok=True)
    written = [
        rep.write_csv(report, out / "detector_benchmark.csv"),
        rep.write_json(report, out / "detector_benchmark.json", command),
        rep.write_markdown(report, out / "detector_benchmark.md", command),
    ]
    if plots:
        written += rep.plot_velocities(report, out)
        written.append(rep.plot_summary(report, out / "detector_summary.png"))
    return written


__all__ = [
    "BenchReport", "ConfigSet", "command_line", "config_from_file", "config_from_mapping", "load_configs", "output_dir",
    "preset_configs", "register", "run", "run_benchmark", "score_case", "write_results",
]
