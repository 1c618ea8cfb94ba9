"""Hyperparameter sweeps: training runs whose settings Optuna draws from a search space, on processes or Ray.

A sweep trains one :class:`TrainConfig` per trial (the base settings with
the trial's values over them, its worlds stepped in batches as ``mof train``
does) and scores its final model on validation episodes: the success rate,
or the mean episode reward. Trials run in rounds of ``parallel``: Optuna
proposes a round, the round runs (in worker processes, or as Ray tasks over
a cluster's nodes), and its results are told back in trial order, so a
sweep's trials and scores depend on its settings and seed only, not on the
backend or on which trial finished first. Each trial's model and exact
config come back to the driver, also from a remote node.

The search space maps a setting to a range or a list, e.g.
``{"hyperparams.learning_rate": {"log_uniform": [1e-5, 1e-3]},
"hyperparams.n_steps": {"choice": [256, 512]}, "residual": {"uniform": [0, 1]}}``:
a :class:`TrainConfig` field, or a dotted path into ``hyperparams`` or
``env_config``.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from agents.catalogue import BACKENDS
from agents.training.config import TrainConfig
from detector.validation import check_choice, check_int

KINDS = ("uniform", "log_uniform", "int", "choice")
"""How a setting is drawn: a float in [low, high], a float with a uniform logarithm, an integer in
[low, high], or one of a list of values (any JSON values)."""

NESTED = ("hyperparams", "env_config")
"""TrainConfig fields a setting's dotted path may reach into."""

METRICS = ("success", "reward")
"""What a trial is scored by on its validation episodes: the success rate, or the mean episode reward."""

SAMPLERS = ("tpe", "random")
"""Optuna's tree-structured Parzen estimator, or independent random draws."""

TRIAL_FILES = ("model.zip", "config.json")
"""The files of a trial's run that come back to the driver."""


@dataclass(frozen=True)
class Dimension:
    """One setting of the search space and how it is drawn."""

    path: str
    kind: str
    values: tuple[Any, ...]
    """``(low, high)``, or the choices."""

    @classmethod
    def parse(cls, path: str, spec: Any) -> Dimension:
        """From ``{"KIND": [...]}``; a ValueError names what is wrong and the valid kinds."""
        if not isinstance(spec, Mapping) or len(spec) != 1:
            raise ValueError(f"space[{path!r}] must be one of {{KIND: [...]}} with KIND one of {list(KINDS)}, "
                             f"got {spec!r}")
        (kind, values), = spec.items()
        check_choice(f"space[{path!r}] kind", kind, KINDS)
        if not isinstance(values, Sequence) or isinstance(values, str):
            raise ValueError(f"space[{path!r}] {kind} needs a list, got {values!r}")
        if kind == "choice":
            if not values:
                raise ValueError(f"space[{path!r}] choice needs at least one value")
            return cls(path, kind, tuple(values))
        if len(values) != 2 or not all(_is_number(v, integer=kind == "int") for v in values):
            what = "integers" if kind == "int" else "numbers"
            raise ValueError(f"space[{path!r}] {kind} needs [low, high], two {what}, got {values!r}")
        low, high = values
        if not low < high or (kind == "log_uniform" and low <= 0):
            bound = "0 < low < high" if kind == "log_uniform" else "low < high"
            raise ValueError(f"space[{path!r}] {kind} needs {bound}, got {values!r}")
        return cls(path, kind, (low, high))

    def distribution(self) -> Any:
        """The Optuna distribution of this setting (choices as their JSON text, so lists may be choices)."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

        if self.kind == "choice":
            return CategoricalDistribution([json.dumps(value) for value in self.values])
        if self.kind == "int":
            return IntDistribution(*self.values)
        return FloatDistribution(*self.values, log=self.kind == "log_uniform")

    def value(self, drawn: Any) -> Any:
        """The setting's value from what Optuna drew."""
        return json.loads(drawn) if self.kind == "choice" else drawn


def _is_number(value: Any, integer: bool) -> bool:
    if isinstance(value, bool):
        return False
    return isinstance(value, int) if integer else isinstance(value, (int, float)) and math.isfinite(value)


def parse_space(space: Mapping[str, Any]) -> tuple[Dimension, ...]:
    """The search space's dimensions; a ValueError names a path that is no setting, or a bad range."""
    if not isinstance(space, Mapping) or not space:
        raise ValueError(f"the search space must be a non-empty JSON object of setting: range, got {space!r}")
    fields = set(TrainConfig.__dataclass_fields__)
    dimensions = []
    for path, spec in space.items():
        head, _, rest = path.partition(".")
        if head not in fields or (rest and head not in NESTED) or (not rest and head in NESTED):
            raise ValueError(f"space setting {path!r} is not a TrainConfig field or a path into {list(NESTED)} "
                             f"(e.g. 'hyperparams.learning_rate'); fields: {sorted(fields)}")
        dimensions.append(Dimension.parse(path, spec))
    return tuple(dimensions)


def with_values(base: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` (TrainConfig fields) with each dotted setting of ``values`` set in it."""
    result = copy.deepcopy(dict(base))
    for path, value in values.items():
        *parents, name = path.split(".")
        node = result
        for parent in parents:
            child = node.get(parent)
            node[parent] = child = dict(child) if isinstance(child, Mapping) else {}
            node = child
        node[name] = value
    return result


@dataclass(frozen=True)
class SweepConfig:
    """A sweep: ``trials`` runs of ``base`` with settings drawn from ``space``, scored by ``metric``."""

    space: Mapping[str, Any]
    base: Mapping[str, Any] = field(default_factory=dict)
    """TrainConfig fields every trial starts from (e.g. ``env_id``, ``total_timesteps``)."""
    trials: int = 8
    parallel: int = 2
    """Trials run at once: the rounds' size, and the worker processes of the ``process`` backend."""
    metric: str = "success"
    eval_episodes: int = 20
    """Validation episodes each trial's final model is scored on."""
    sampler: str = "tpe"
    seed: int = 0
    """Seed of the sampler's draws."""
    backend: str = "process"
    ray_address: str | None = None
    """The Ray cluster of the ``ray`` backend (``HOST:PORT``, ``auto``); None: ``RAY_ADDRESS``, else a local
    cluster of ``parallel`` trials' CPUs started for the sweep."""

    def __post_init__(self) -> None:
        parse_space(self.space)
        if not isinstance(self.base, Mapping):
            raise TypeError(f"base must be a mapping of TrainConfig fields, got {type(self.base).__name__}")
        check_int("trials", self.trials, 1, 10_000)
        check_int("parallel", self.parallel, 1, 1024)
        check_choice("metric", self.metric, METRICS)
        check_int("eval_episodes", self.eval_episodes, 1, 10_000)
        check_choice("sampler", self.sampler, SAMPLERS)
        check_int("seed", self.seed, 0, 2**31 - 1)
        check_choice("backend", self.backend, BACKENDS)
        if self.ray_address is not None and (not isinstance(self.ray_address, str) or not self.ray_address):
            raise TypeError(f"ray_address must be a cluster address (HOST:PORT, auto), got {self.ray_address!r}")
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError(f"ray_address is for the ray backend, not {self.backend!r}")

    @property
    def dimensions(self) -> tuple[Dimension, ...]:
        return parse_space(self.space)

    def trial_config(self, values: Mapping[str, Any]) -> TrainConfig:
        """The training run of a trial with ``values``: no progress bar, and unless ``base`` asks for them no
        checkpoints and no evaluations during training (a ValueError when the values make no valid TrainConfig)."""
        fields = with_values({"checkpoint_freq": 0, "eval_freq": 0} | dict(self.base), values) | {"progress_bar": False}
        return TrainConfig.from_dict(fields)

    def check(self) -> None:
        """Raise before anything runs when the base settings, or any end of a range or choice (the other
        settings at their first values), make a bad run."""
        from agents.envs import check_env_id
        from agents.training.runs import check_hyperparams

        check_env_id(self.trial_config({}).env_id)
        first = {d.path: d.values[0] for d in self.dimensions}
        for dimension in self.dimensions:
            for value in dimension.values:
                config = self.trial_config(first | {dimension.path: value})
                check_hyperparams(config.algo, config.hyperparams)


def score(config: TrainConfig, model_path: Path, episodes: int) -> dict[str, float]:
    """The model's success rate, mean reward and mean time to goal (s; nan without a success) on the first
    ``episodes`` validation episodes of its environment."""
    from agents.envs import make_env
    from agents.episodes import run_episode
    from agents.policies.registry import make_policy
    from agents.seeds import validation_seeds

    policy = make_policy("ppo", config.perception, model_path=model_path)
    env = make_env(config.env_id, config.perception, dict(config.env_config) | {"info": "full"})
    try:
        records = [run_episode(env, policy, seed) for seed in validation_seeds(episodes)]
    finally:
        env.close()
    times = [r.time for r in records if r.outcome == "success"]
    return {"success": sum(r.outcome == "success" for r in records) / len(records),
            "reward": sum(r.reward for r in records) / len(records),
            "time_to_goal": sum(times) / len(times) if times else math.nan}


def run_trial(config: TrainConfig, episodes: int) -> dict[str, Any]:
    """Train ``config`` in a temporary folder and score its model; the scores, timings and the run's files."""
    from agents.training.runs import train

    with tempfile.TemporaryDirectory(prefix="mof-trial") as folder:
        result = train(config, Path(folder))
        start = time.perf_counter()
        scores = score(config, result.model_path, episodes)
        files = {name: (Path(folder) / name).read_bytes() for name in TRIAL_FILES}
    return scores | {"timesteps": result.timesteps, "train_seconds": result.seconds,
                     "steps_per_second": result.steps_per_second, "eval_seconds": time.perf_counter() - start,
                     "files": files}


Runner = Callable[[Sequence[TrainConfig], int], Iterator[dict[str, Any]]]
"""Runs a round of trials (configs, validation episodes), yielding their results in the configs' order."""


def _in_process(configs: Sequence[TrainConfig], episodes: int) -> Iterator[dict[str, Any]]:
    for config in configs:
        yield run_trial(config, episodes)


@contextlib.contextmanager
def _process_pool(parallel: int) -> Iterator[Runner]:
    """A runner on ``parallel`` spawned worker processes kept for the whole sweep (none for 1)."""
    if parallel == 1:
        yield _in_process
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(parallel, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield lambda configs, episodes: pool.map(run_trial, configs, [episodes] * len(configs))


def _ray_runner(ray: Any) -> Runner:
    """A runner that sends each trial to the cluster as a task of its training's worker processes' CPUs."""
    remote = ray.remote(run_trial)

    def run(configs: Sequence[TrainConfig], episodes: int) -> Iterator[dict[str, Any]]:
        pending = [remote.options(num_cpus=c.workers, scheduling_strategy="SPREAD").remote(c, episodes)
                   for c in configs]
        for result in pending:
            yield ray.get(result)

    return run


def _sampler(config: SweepConfig) -> Any:
    from optuna.samplers import RandomSampler, TPESampler

    if config.sampler == "random":
        return RandomSampler(seed=config.seed)
    return TPESampler(seed=config.seed, constant_liar=True)  # a round's trials are drawn before any is told


@dataclass
class Sweep:
    """A checked sweep (:func:`prepare_sweep`); :meth:`run` runs its trials into a folder, ``records`` holds them."""

    config: SweepConfig
    records: list[dict[str, Any]] = field(default_factory=list)

    def run(self, out_dir: Path, runner: Runner | None = None,
            report: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
        """Run every trial; each trial's files go to ``out_dir/trial_NNN/`` and every record to
        ``out_dir/sweep.json`` as it comes. ``report`` sees each record; ``runner`` overrides the backend's."""
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        config = self.config
        study = optuna.create_study(direction="maximize", sampler=_sampler(config))
        distributions = {d.path: d.distribution() for d in config.dimensions}
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        with self._runner(runner) as run:
            while len(self.records) < config.trials:
                size = min(config.parallel, config.trials - len(self.records))
                trials = [study.ask(distributions) for _ in range(size)]
                values = [{d.path: d.value(t.params[d.path]) for d in config.dimensions} for t in trials]
                configs = [config.trial_config(v) for v in values]
                for trial, trial_values, trial_config, result in zip(trials, values, configs,
                                                                      run(configs, config.eval_episodes)):
                    study.tell(trial, result[config.metric])
                    self.records.append(self._record(out_dir, trial.number, trial_values, trial_config, result))
                    self._write(out_dir)
                    if report is not None:
                        report(self.records[-1])
        return self.records

    def _runner(self, runner: Runner | None) -> contextlib.AbstractContextManager[Runner]:
        if runner is not None:
            return contextlib.nullcontext(runner)
        if self.config.backend == "process":
            return _process_pool(self.config.parallel)
        return _ray_context(self.config)

    @staticmethod
    def _record(out_dir: Path, number: int, values: Mapping[str, Any], config: TrainConfig,
                result: Mapping[str, Any]) -> dict[str, Any]:
        folder = out_dir / f"trial_{number:03d}"
        folder.mkdir(exist_ok=True)
        for name, data in result["files"].items():
            (folder / name).write_bytes(data)
        scores = {k: v for k, v in result.items() if k != "files"}
        return {"trial": number, "values": dict(values), **scores, "model": str(folder / "model.zip"),
                "train_config": config.to_dict()}

    def best(self) -> dict[str, Any]:
        """The record of the best trial so far (:func:`ranked`'s first)."""
        return ranked(self.records, self.config.metric)[0]

    def _write(self, out_dir: Path) -> None:
        from agents.bench.navigation_report import json_safe

        summary = {"sweep": _sweep_dict(self.config), "best_trial": self.best()["trial"], "trials": self.records}
        (out_dir / "sweep.json").write_text(json.dumps(json_safe(summary), indent=2, allow_nan=False) + "\n")


def _sweep_dict(config: SweepConfig) -> dict[str, Any]:
    return json.loads(json.dumps(dataclasses.asdict(config)))


@contextlib.contextmanager
def _ray_context(config: SweepConfig) -> Iterator[Runner]:
    """A runner on :func:`agents.cluster.ray_cluster`'s cluster (a local one: ``parallel`` trials' CPUs)."""
    from agents.cluster import ray_cluster

    with ray_cluster(config.ray_address, config.parallel * config.trial_config({}).workers) as ray:
        yield _ray_runner(ray)


def prepare_sweep(config: SweepConfig) -> Sweep:
    """Check ``config`` (Optuna installed, the base run and the space's first values valid) before any trial."""
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise ValueError("sweeps need Optuna: pip install 'moving-objects-flow[rl]'") from None
    config.check()
    return Sweep(config)


def ranked(records: Sequence[dict[str, Any]], metric: str) -> list[dict[str, Any]]:
    """The trials best first: by ``metric``, then by the other metric, then the earlier trial."""
    other = next(m for m in METRICS if m != metric)
    return sorted(records, key=lambda r: (-r[metric], -r[other], r["trial"]))


def table(records: Sequence[dict[str, Any]], metric: str) -> str:
    """The trials as a Markdown table, best first (:func:`ranked`)."""
    rows = ranked(records, metric)
    paths = list(rows[0]["values"]) if rows else []
    lines = ["| trial | " + " | ".join(paths) + " | success | reward | time to goal s | env steps/s |",
             "|---" * (len(paths) + 5) + "|"]
    for r in rows:
        values = " | ".join(_cell(r["values"][p]) for p in paths)
        time_to_goal = f"{r['time_to_goal']:.1f}" if math.isfinite(r["time_to_goal"]) else "-"
        lines.append(f"| {r['trial']} | {values} | {r['success']:.2f} | {r['reward']:.2f} | {time_to_goal} | "
                     f"{r['steps_per_second']:.0f} |")
    return "\n".join(lines) + "\n"


def _cell(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else json.dumps(value)


__all__ = ["Dimension", "KINDS", "METRICS", "NESTED", "SAMPLERS", "Sweep", "SweepConfig", "parse_space",
           "prepare_sweep", "ranked", "run_trial", "score", "table", "with_values"]
