"""Env steps per second of the batched numpy funnel against the single gymnasium env.

    python benchmarks/funnel_training.py

Both are measured in the same run, on the wide funnel with random actions, and the ratio is
printed with them as one JSON line (ratios stay meaningful on a loaded machine).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from training.funnel_env import BatchedFunnelVecEnv, FunnelSphereEnv


def single_env_steps_per_second(steps: int, seed: int) -> float:
    env = FunnelSphereEnv()
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 3)).astype(np.float32)
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def batched_env_steps_per_second(num_envs: int, steps: int, seed: int) -> float:
    env = BatchedFunnelVecEnv(num_envs, seed=seed)
    batches = max(1, steps // num_envs)
    actions = np.random.default_rng(seed).uniform(-1, 1, (batches, num_envs, 3))
    env.reset()
    start = time.perf_counter()
    for action in actions:
        env.step(action.astype(np.float32))
    return batches * num_envs / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--single-steps", type=int, default=20_000)
    parser.add_argument("--batched-steps", type=int, default=400_000)
    parser.add_argument("--num-envs", type=int, default=100, help="as in training/train.py")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if min(args.single_steps, args.batched_steps, args.num_envs) < 1:
        parser.error("step counts and --num-envs must be positive")
    single = single_env_steps_per_second(args.single_steps, args.seed)
    batched = batched_env_steps_per_second(args.num_envs, args.batched_steps, args.seed)
    print(
        json.dumps(
            {
                "benchmark": "funnel_training",
                "num_envs": args.num_envs,
                "single_env_steps_per_s": round(single),
                "batched_env_steps_per_s": round(batched),
                "ratio": round(batched / single, 1),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
