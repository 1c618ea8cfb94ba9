"""Training throughput: environment steps per second during PPO, against stepping the same env alone.

Prints one table (medians over repeats, all measured in this run) for the
main scenario (``mof_env/Crossing-v0``, detected observations):

- baseline: one process stepping the env with random actions (no learning);
- PPO with 1 env in-process (``DummyVecEnv``);
- PPO with 2 envs in spawned worker processes (``SubprocVecEnv``): ``mof train``
  before batches (``--single-envs``), the reference of the rows below;
- PPO with ``--worlds`` worlds as one batch in-process (``BatchVecEnv``), and
  spread over 2 worker processes (``WorkerBatches``): ``mof train --n-envs
  W [--workers 2]`` (target: 3x the reference);

each as env steps/s including PPO's gradient updates, and its ratio to the
baseline and to the reference. Every run collects rollouts of the same size
(``n_steps`` x envs = 2048 steps) with the shipped model's other settings, so
each does the same learning per step. Worker start-up is excluded (the clock
starts at ``learn``).

Run: ``python benchmarks/bench_training.py [--steps 4096] [--worlds 64] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

from agents.envs import make_env
from agents.training.runs import TrainConfig, build_model, make_vec_env

ENV_ID = "mof_env/Crossing-v0"
HYPERPARAMS = {"batch_size": 256, "policy_kwargs": {"net_arch": [128, 128]}}
"""The shipped model's PPO settings (n_epochs 10, the default) but ``n_steps``, set per run to 2048 / envs."""
ROLLOUT = 2048
"""Steps per rollout, all envs together."""


def env_alone(steps: int) -> float:
    """Env steps/s of one process with random actions, resetting as episodes end."""
    env = make_env(ENV_ID, "detector")
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def ppo(steps: int, n_envs: int, vector_env: bool, workers: int = 1) -> float:
    """Env steps/s of PPO learning for ``steps`` steps with ``n_envs`` environments (batched: ``vector_env``)."""
    import torch

    torch.set_num_threads(1)
    config = TrainConfig(env_id=ENV_ID, n_envs=n_envs, workers=workers, vector_env=vector_env, total_timesteps=steps,
                         progress_bar=False, eval_freq=0, checkpoint_freq=0,
                         hyperparams=HYPERPARAMS | {"n_steps": ROLLOUT // n_envs})
    vec_env = make_vec_env(config)
    try:
        model = build_model(config, vec_env, None)
        start = time.perf_counter()
        model.learn(steps)
        return model.num_timesteps / (time.perf_counter() - start)
    finally:
        vec_env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4096, help="env steps per run (a multiple of 2048)")
    parser.add_argument("--worlds", type=int, default=64, help="worlds of the batched runs (dividing 2048, even)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if ROLLOUT % args.worlds or args.worlds % 2:
        parser.error("--worlds must be even and divide 2048")
    reference = "PPO, 2 envs in worker processes (mof train --single-envs)"
    rows = {
        "env alone, random actions (baseline)": lambda: env_alone(args.steps),
        "PPO, 1 env in-process": lambda: ppo(args.steps, 1, False),
        reference: lambda: ppo(args.steps, 2, False),
        f"PPO, {args.worlds} worlds as one batch in-process": lambda: ppo(args.steps, args.worlds, True),
        f"PPO, {args.worlds} worlds over 2 worker processes": lambda: ppo(args.steps, args.worlds, True, 2),
    }
    medians = {name: statistics.median(run() for _ in range(args.repeats)) for name, run in rows.items()}
    base = medians["env alone, random actions (baseline)"]
    print(f"{ENV_ID}, detected observations; {args.steps} steps per run, rollouts of {ROLLOUT} steps, "
          f"median of {args.repeats}")
    print("| setup | env steps/s | ratio to baseline | ratio to mof train --single-envs |\n|---|---|---|---|")
    for name, value in medians.items():
        print(f"| {name} | {value:.0f} | {value / base:.2f} | {value / medians[reference]:.2f} |")


if __name__ == "__main__":
    main()
