"""Env steps/s of CrowdNav's circle crossing against ``mof_env/CrowdNavCircle-v0``, in one run.

Rows (median of ``--repeats`` runs of ``--seconds`` each, the rows taken in
turns in every round so that a shared machine's load falls on all of them):

* CrowdNav (vita-epfl/CrowdNav, ``crowd_sim``): ``CrowdSim-v0`` made as in
  ``crowd_nav/test.py`` from ``crowd_nav/configs/env.config`` (``test_sim =
  circle_crossing``, time step 0.25 s, ``sim.human_num`` set to each
  ``--humans``), humans driven by ORCA through Python-RVO2, no sensors; the
  robot goes at ``v_pref`` straight to its goal (``--crowdnav-robot orca``:
  CrowdNav's ORCA policy). It runs in a subprocess of another interpreter, once
  per RVO2 build: ``--crowdnav-python`` (RVO2 as its setup.py builds it: the C++
  library without optimisation flags, the Cython wrapper with Python's -O3) and
  ``--crowdnav-python-o3`` (the C++ library too with -O3).
* this project's ``mof_env/CrowdNavCircle-v0`` (``scenario_params.n_humans``)
  made with ``agents.envs.make_env``: lidar off (``oracle`` perception,
  ``lidar.enabled=False``), lidar on (``oracle``: the lidar runs, the detector
  is off) and lidar + detector (``detector`` perception); the robot commands
  full speed toward its goal (holonomic, own frame), default full ``info``.

Both envs are reset when an episode ends (collision, goal, time limit) and the
resets count in the time. The ratio is each row's steps/s over CrowdNav -O3's at
the same number of humans; the project's target is lidar + detector >= 1.0x.

Set-up (CrowdNav is never a dependency of the project; Python 3.11, cmake, g++)::

    B=$HOME/crowdnav_bench; mkdir -p $B/CrowdNav $B/rvo2_default $B/rvo2_o3; cd $B
    git clone https://github.com/vita-epfl/CrowdNav CrowdNav            # or: git archive HEAD | tar -x -C CrowdNav
    git clone https://github.com/sybrenstuvel/Python-RVO2 rvo2_default
    git clone https://github.com/sybrenstuvel/Python-RVO2 rvo2_o3
    for v in venv_default venv_o3; do python3.11 -m venv $v
        $v/bin/pip install "Cython<3" wheel setuptools numpy matplotlib gym==0.26.2; done
    # RVO2 as its setup.py builds it (cmake with CMAKE_CXX_FLAGS=-fPIC only: no -O)
    (cd rvo2_default && ../venv_default/bin/python setup.py build \\
        && ../venv_default/bin/pip install --no-build-isolation .)
    # RVO2 with -O3: configure build/RVO2 first, setup.py then only runs `cmake --build`
    (cd rvo2_o3 && mkdir -p build/RVO2 && cd build/RVO2 \\
        && cmake ../.. -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS="-fPIC -O3" && cmake --build . \\
        && cd ../.. && ../venv_o3/bin/python setup.py build \\
        && ../venv_o3/bin/pip install --no-build-isolation .)

Install with pip, not ``setup.py install``: that installs a zipped egg, and
both venvs would then load the one ``rvo2`` .so extracted to the same
``~/.cache/Python-Eggs`` path. gym 0.26.2 installs and imports on Python 3.11
(with numpy 2), so no shim is needed; CrowdSim declares no spaces, so the env is
made with ``disable_env_checker=True``, and gym's ``OrderEnforcing`` wrapper
passes CrowdNav's old API (``reset(phase=...)``, 4-tuple ``step``) through.

Run::

    python benchmarks/bench_crowdnav.py --crowdnav $B/CrowdNav \\
        --crowdnav-python $B/venv_default/bin/python \\
        --crowdnav-python-o3 $B/venv_o3/bin/python [--seconds 10] [--repeats 3] [--humans 5 10]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

ENV_ID = "mof_env/CrowdNavCircle-v0"
MOF_SETUPS: dict[str, tuple[str, dict[str, Any]]] = {
    "mof_env, lidar off": ("oracle", {"lidar": {"enabled": False}}),
    "mof_env, lidar on": ("oracle", {}),
    "mof_env, lidar + detector": ("detector", {}),
}
"""Label -> (perception for ``agents.envs.make_env``, env config on top of the scenario's)."""
TARGET_SETUP = "mof_env, lidar + detector"
TARGET_RATIO = 1.0
MARK = "@@ "
"""Prefix of the worker's protocol lines on its stdout (anything else it prints is ignored)."""

WORKER = r'''
import configparser, json, logging, math, sys, time
sys.path.insert(0, sys.argv[1])
logging.disable(logging.CRITICAL)
import gym, numpy as np, rvo2
import crowd_sim  # noqa: F401 - registers CrowdSim-v0
from crowd_sim.envs.policy.orca import ORCA
from crowd_sim.envs.utils.action import ActionXY
from crowd_sim.envs.utils.robot import Robot

ROBOT = sys.argv[2]
CONFIG = sys.argv[1] + "/crowd_nav/configs/env.config"


def say(obj):
    sys.stdout.write("@@ " + json.dumps(obj) + "\n")
    sys.stdout.flush()


def make(humans):
    config = configparser.RawConfigParser()
    config.read(CONFIG)
    config.set("sim", "human_num", str(humans))
    config.set("sim", "test_sim", "circle_crossing")
    config.set("env", "time_step", "0.25")
    env = gym.make("CrowdSim-v0", disable_env_checker=True)
    env.configure(config)
    robot = Robot(config, "robot")
    robot.set_policy(ORCA())
    env.set_robot(robot)
    return env, robot


def toward_goal(robot):
    dx, dy = robot.gx - robot.px, robot.gy - robot.py
    d = math.hypot(dx, dy)
    s = robot.v_pref / d if d > 1e-9 else 0.0
    return ActionXY(dx * s, dy * s)


def run(env, robot, seconds):
    ob = env.reset(phase="test")
    steps = episodes = 0
    start = time.perf_counter()
    while True:
        action = robot.act(ob) if ROBOT == "orca" else toward_goal(robot)
        ob, _, done, _ = env.step(action)
        steps += 1
        if done:
            episodes += 1
            ob = env.reset(phase="test")
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return {"steps": steps, "elapsed": elapsed, "episodes": episodes}


envs = {}
say({"ready": True, "rvo2": rvo2.__file__, "gym": gym.__version__, "numpy": np.__version__,
     "python": sys.version.split()[0]})
for line in sys.stdin:
    request = json.loads(line)
    humans = request["humans"]
    if humans not in envs:
        envs[humans] = make(humans)
    say(run(*envs[humans], request["seconds"]))
'''


class Runner(Protocol):
    """Something that steps an env for ``seconds`` and gives its steps/s (and counts steps and episodes)."""

    steps: int
    episodes: int

    def rate(self, seconds: float) -> float: ...


@dataclass
class CrowdNavWorker:
    """A CrowdNav process (one interpreter, one RVO2 build), asked for runs over a line protocol."""

    python: str
    crowdnav: Path
    robot: str
    process: subprocess.Popen[str] = field(init=False)
    about: dict[str, Any] = field(init=False)

    def __post_init__(self) -> None:
        self.process = subprocess.Popen(
            [self.python, "-c", WORKER, str(self.crowdnav), self.robot], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=str(self.crowdnav),
        )
        self.about = self._reply()

    def _reply(self) -> dict[str, Any]:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            if line.startswith(MARK):
                return json.loads(line[len(MARK):])
        raise RuntimeError(f"the CrowdNav worker ({self.python}) exited with {self.process.wait()}; run it by hand: "
                           f"{self.python} -c 'import gym, rvo2, crowd_sim' from {self.crowdnav}")

    def run(self, humans: int, seconds: float) -> dict[str, Any]:
        """Steps, episodes ended and elapsed time of CrowdSim-v0 with ``humans`` humans over ``seconds``."""
        assert self.process.stdin is not None
        self.process.stdin.write(json.dumps({"humans": humans, "seconds": seconds}) + "\n")
        self.process.stdin.flush()
        return self._reply()

    def close(self) -> None:
        if self.process.stdin is not None:
            self.process.stdin.close()
        self.process.wait(timeout=30)


@dataclass
class CrowdNavRow:
    """One CrowdNav row: a worker at a number of humans."""

    worker: CrowdNavWorker
    humans: int
    steps: int = 0
    episodes: int = 0

    def rate(self, seconds: float) -> float:
        reply = self.worker.run(self.humans, seconds)
        self.steps += reply["steps"]
        self.episodes += reply["episodes"]
        return reply["steps"] / reply["elapsed"]


def goal_action(info: dict[str, Any]) -> np.ndarray:
    """Full speed toward the goal, in the holonomic robot's own frame (actions are in [-1, 1])."""
    x, y, yaw = info["robot_pose"][:3]
    dx, dy = np.asarray(info["goal"][:2], float) - (x, y)
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([c * dx + s * dy, -s * dx + c * dy])
    norm = float(np.hypot(*local))
    return (local / norm if norm > 1e-9 else np.zeros(2)).astype(np.float32)


@dataclass
class MofRow:
    """One mof_env row: ``CrowdNavCircle-v0`` through a perception and a config, made once and kept."""

    perception: str
    config: dict[str, Any]
    humans: int
    steps: int = 0
    episodes: int = 0
    env: Any = field(init=False)
    info: dict[str, Any] = field(init=False)

    def __post_init__(self) -> None:
        import mof_env  # noqa: F401 - registers the ids
        from agents.envs import make_env

        config = self.config | {"scenario_params": {"n_humans": self.humans}}
        self.env = make_env(ENV_ID, self.perception, config)  # type: ignore[arg-type]
        _, self.info = self.env.reset(seed=0)

    def rate(self, seconds: float) -> float:
        steps = 0
        start = time.perf_counter()
        while True:
            _, _, terminated, truncated, self.info = self.env.step(goal_action(self.info))
            steps += 1
            if terminated or truncated:
                self.episodes += 1
                _, self.info = self.env.reset()
            elapsed = time.perf_counter() - start
            if elapsed >= seconds:
                self.steps += steps
                return steps / elapsed


@dataclass
class Row:
    """A table row and its measurements."""

    setup: str
    humans: int
    runner: Runner
    rates: list[float] = field(default_factory=list)

    @property
    def median(self) -> float:
        return statistics.median(self.rates)


def crowdnav_rows(args: argparse.Namespace) -> tuple[list[Row], list[CrowdNavWorker]]:
    """CrowdNav rows for each interpreter given (none, with a message saying how, without ``--crowdnav``)."""
    builds = [("CrowdNav, RVO2 default", args.crowdnav_python), ("CrowdNav, RVO2 -O3", args.crowdnav_python_o3)]
    given = [(label, python) for label, python in builds if python]
    if args.crowdnav is None or not given:
        print("Skipping the CrowdNav rows: give --crowdnav DIR (a vita-epfl/CrowdNav checkout) and "
              "--crowdnav-python PATH and/or --crowdnav-python-o3 PATH (interpreters of venvs with gym==0.26.2, "
              "numpy, matplotlib and Python-RVO2); the module docstring has the set-up steps "
              f"(python {Path(__file__).name} --help).\n")
        return [], []
    rows: list[Row] = []
    workers: list[CrowdNavWorker] = []
    for label, python in given:
        worker = CrowdNavWorker(python, Path(args.crowdnav).resolve(), args.crowdnav_robot)
        workers.append(worker)
        print(f"{label}: {python} (Python {worker.about['python']}, gym {worker.about['gym']}, "
              f"numpy {worker.about['numpy']}, rvo2 {worker.about['rvo2']})")
        rows += [Row(label, n, CrowdNavRow(worker, n)) for n in args.humans]
    return rows, workers


def mof_rows(humans: list[int]) -> list[Row]:
    return [Row(label, n, MofRow(perception, config, n))
            for label, (perception, config) in MOF_SETUPS.items() for n in humans]


def measure(rows: list[Row], seconds: float, repeats: int, warmup: float) -> None:
    """Warm every row up once (numba compilation, caches), then ``repeats`` rounds over all rows in turn."""
    for row in rows:
        row.runner.rate(warmup)
        row.runner.steps = row.runner.episodes = 0
    for round_ in range(repeats):
        for row in rows:
            row.rates.append(row.runner.rate(seconds))
        print(f"round {round_ + 1}/{repeats} done", file=sys.stderr)


def table(rows: list[Row], reference: Callable[[int], float | None]) -> str:
    """The Markdown table: setup, humans, median steps/s (and the runs), steps per episode, ratio to CrowdNav -O3."""
    lines = ["| setup | humans | steps/s (median) | runs | steps/episode | vs CrowdNav -O3 |",
             "|---|---:|---:|---|---:|---:|"]
    for row in sorted(rows, key=lambda r: r.humans):
        ref = reference(row.humans)
        ratio = f"{row.median / ref:.2f}x" if ref else "n/a"
        runs = ", ".join(f"{r:.0f}" for r in row.rates)
        per_episode = f"{row.runner.steps / row.runner.episodes:.1f}" if row.runner.episodes else "-"
        lines.append(f"| {row.setup} | {row.humans} | {row.median:.0f} | {runs} | {per_episode} | {ratio} |")
    return "\n".join(lines)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0, help="length of one run (s)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per row; the table gives the median")
    parser.add_argument("--humans", type=int, nargs="+", default=[5, 10], help="numbers of humans")
    parser.add_argument("--warmup", type=float, default=2.0, help="one untimed run per row first (s)")
    parser.add_argument("--crowdnav", type=Path, default=None, help="a vita-epfl/CrowdNav checkout")
    parser.add_argument("--crowdnav-python", default=None, help="interpreter with RVO2 built as its setup.py does")
    parser.add_argument("--crowdnav-python-o3", default=None, help="interpreter with RVO2 built with -O3")
    parser.add_argument("--crowdnav-robot", choices=("goal", "orca"), default="goal",
                        help="CrowdNav's robot: straight to the goal at v_pref, or CrowdNav's ORCA policy")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.repeats < 1 or args.warmup < 0 or min(args.humans) < 1:
        parser.error("--seconds > 0, --repeats >= 1, --warmup >= 0 and --humans >= 1 are needed")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    started = time.perf_counter()
    cn_rows, workers = crowdnav_rows(args)
    rows = cn_rows + mof_rows(args.humans)
    try:
        measure(rows, args.seconds, args.repeats, args.warmup)
    finally:
        for worker in workers:
            worker.close()
    o3 = {row.humans: row.median for row in rows if row.setup == "CrowdNav, RVO2 -O3"}
    print(f"\n{ENV_ID} vs CrowdSim-v0 circle crossing, dt 0.25 s, CrowdNav robot: {args.crowdnav_robot}; "
          f"median of {args.repeats} x {args.seconds:g} s\n")
    print(table(rows, o3.get))
    for n in args.humans:
        target = next(r for r in rows if r.setup == TARGET_SETUP and r.humans == n)
        if n in o3:
            ok = target.median >= TARGET_RATIO * o3[n]
            print(f"\n{n} humans: lidar + detector at {target.median / o3[n]:.2f}x CrowdNav -O3 "
                  f"(target >= {TARGET_RATIO:.1f}x): {'met' if ok else 'NOT met'}", end="")
    print(f"\n\n(total {time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
