"""Running the navigation benchmark: its configuration, its tasks, and the process-pool and Ray backends.

Every cell runs the same test episodes (seeds from :func:`agents.seeds.test_seeds`),
split into tasks of ``chunk`` episodes that worker processes (or a Ray
cluster, :mod:`agents.cluster`) run; the Ray backend's results equal the
process backend's for the same tasks.
"""

from __future__ import annotations

import functools
import json
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping, Sequence

from agents.catalogue import (BACKENDS, DEFAULT_POLICIES, DEFAULT_SCENARIOS, NAVIGATION_SCENES, PERCEPTIONS,
                              POLICY_NAMES, SCENARIO_IDS)
from agents.policies.learned import SHIPPED_MODELS
from agents.bench.navigation_cells import Cell, Task, run_task, scene_config
from agents.cluster import ray_cluster
from agents.seeds import test_seeds
from agents.training.progress import Progress
from detector.validation import check_choice, check_int


@dataclass(frozen=True)
class NavigationBenchConfig:
    """What to run: ``episodes`` test episodes for every scenario x policy x perception cell."""

    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    policies: tuple[str, ...] = DEFAULT_POLICIES
    perceptions: tuple[str, ...] = PERCEPTIONS
    episodes: int = 500
    seed_offset: int = 0
    """Test seeds start this far into the test range."""
    workers: int = 2
    chunk: int = 25
    """Episodes per task sent to a worker."""
    backend: str = "process"
    ray_address: str | None = None
    """The Ray cluster of the ``ray`` backend (``HOST:PORT``, ``auto``); None: ``RAY_ADDRESS``, else a local
    cluster of ``workers`` CPUs started for the run."""
    models: Mapping[str, str] = field(default_factory=dict)
    """Learned model per scenario for ``ppo`` cells (the shipped models by default)."""
    scenes: tuple[str, ...] = ("default",)
    """What walks and which lidar, per scenario (:data:`agents.catalogue.NAVIGATION_SCENES`)."""
    scenario_params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """``scenario_params`` per scenario (e.g. ``{"crowdnav_circle": {"n_humans": 10}}``)."""

    def __post_init__(self) -> None:
        for name, valid in (("scenarios", SCENARIO_IDS), ("policies", POLICY_NAMES), ("perceptions", PERCEPTIONS),
                            ("scenes", NAVIGATION_SCENES)):
            values = getattr(self, name)
            if not values:
                raise ValueError(f"{name} must not be empty; valid: {sorted(valid)}")
            for value in values:
                check_choice(name, value, list(valid))
        check_int("episodes", self.episodes, 1, 100_000)
        check_int("seed_offset", self.seed_offset, 0, 100_000 - self.episodes)
        check_int("workers", self.workers, 1, 1024)
        check_int("chunk", self.chunk, 1, 100_000)
        check_choice("backend", self.backend, BACKENDS)
        if self.ray_address is not None and (not isinstance(self.ray_address, str) or not self.ray_address):
            raise TypeError(f"ray_address must be a cluster address (HOST:PORT, auto), got {self.ray_address!r}")
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError(f"ray_address is for the ray backend, not {self.backend!r}")
        for scenario in self.models:
            check_choice("models scenario", scenario, list(SCENARIO_IDS))
        for scenario, params in self.scenario_params.items():
            check_choice("scenario_params scenario", scenario, list(self.scenarios))
            if not isinstance(params, Mapping):
                raise TypeError(f"scenario_params of {scenario} must be a mapping, got {type(params).__name__}")

    def model_for(self, scenario: str) -> str | None:
        """The ``ppo`` model of ``scenario``: given, shipped, or None when there is none."""
        if scenario in self.models:
            return str(self.models[scenario])
        shipped = SHIPPED_MODELS.get(scenario)
        return str(shipped) if shipped is not None and shipped.is_file() else None

    def cells(self) -> tuple[list[Cell], list[str]]:
        """The cells to run, and a note for each cell skipped: a ``ppo`` one without a model, a scene the
        scenario cannot have."""
        cells, skipped = [], []
        for scenario in self.scenarios:
            scenes = [scene for scene in self.scenes if scene_config(scenario, scene) is not None]
            skipped += [f"{scenario}/{scene}: its walkers are persons only" for scene in self.scenes
                        if scene not in scenes]
            for policy in self.policies:
                model = self.model_for(scenario) if policy == "ppo" else None
                if policy == "ppo" and model is None:
                    skipped.append(f"{scenario}/ppo: no model (pass --model {scenario}=PATH)")
                    continue
                params = json.dumps(dict(self.scenario_params.get(scenario, {})), sort_keys=True)
                cells += [Cell(scenario, policy, perception, model, scene, params)  # type: ignore[arg-type]
                          for scene in scenes for perception in self.perceptions]
        return cells, skipped

    def tasks(self) -> list[Task]:
        """Every cell's test seeds, cut into chunks."""
        seeds = test_seeds(self.episodes, self.seed_offset)
        cells, _ = self.cells()
        return [Task(cell, tuple(seeds[i:i + self.chunk])) for cell in cells for i in range(0, len(seeds), self.chunk)]


def _run_processes(tasks: Sequence[Task], workers: int) -> Iterator[list[dict[str, Any]]]:
    if workers == 1:
        yield from map(run_task, tasks)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for future in as_completed([pool.submit(run_task, task) for task in tasks]):
            yield future.result()


def _run_ray(tasks: Sequence[Task], workers: int, address: str | None = None) -> Iterator[list[dict[str, Any]]]:
    """Run the tasks as Ray tasks spread over the nodes of :func:`agents.cluster.ray_cluster`'s cluster."""
    with ray_cluster(address, workers) as ray:
        remote = ray.remote(run_task).options(scheduling_strategy="SPREAD")
        pending = [remote.remote(task) for task in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])


def _backend(config: NavigationBenchConfig) -> Callable[[Sequence[Task], int], Iterator[list[dict[str, Any]]]]:
    """The runner of ``config.backend``."""
    if config.backend == "ray":
        return functools.partial(_run_ray, address=config.ray_address)
    return _run_processes


def run_benchmark(config: NavigationBenchConfig, progress: bool = True,
                  runner: Callable[[Sequence[Task], int], Iterator[list[dict[str, Any]]]] | None = None
                  ) -> tuple[list[dict[str, Any]], float]:
    """All episode records of ``config`` and the wall time (s); ``runner`` overrides the backend's."""
    tasks = config.tasks()
    run = runner or _backend(config)
    records: list[dict[str, Any]] = []
    start = time.perf_counter()
    with Progress(sum(len(t.seeds) for t in tasks), "episode", "navigation benchmark", enabled=progress) as bar:
        for batch in run(tasks, config.workers):
            records += batch
            bar.update(len(batch))
    return records, time.perf_counter() - start


__all__ = ["NavigationBenchConfig", "run_benchmark"]
