"""Difficulty of `iphyre` for DeepPHY's MOCK agent: S.R.@1 and S.R.@10 over a split, mean and std over runs.

Each episode is one game with up to 10 attempts; every attempt is a fresh MOCK plan (`codec.mock`). Baseline: the
paper's MOCK row for I-PHYRE, 23.33 % @1 and 53.33 % @10; the issue asks for 10-40 % and 35-75 % on the test games.

    python benchmarks/iphyre_mock.py [--split test] [--runs 3] [--task-file PATH] [--fps 10]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from icprl_envs_phyre.iphyre.env import IPhyreEnv

PAPER_MOCK = {1: 23.33, 10: 53.33}


def first_success(env: IPhyreEnv, task_id: str, rng: np.random.Generator) -> int | None:
    """The attempt (1-based) on which MOCK first solves the game, or None within the env's attempts."""
    history: list = []
    for attempt in range(1, env.protocol.max_attempts + 1):
        env.reset(options={"task_id": task_id})
        if env.step(env.codec.mock(rng, history))[4]["solved"]:
            return attempt
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--split", default="test")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--task-file")
    parser.add_argument("--fps", type=int, default=10)
    args = parser.parse_args()
    env = IPhyreEnv(task_file=args.task_file, fps=args.fps, record_keyframes=False, render_mode=None)
    ids = env.task_ids(args.split)
    rates: dict[int, list[float]] = {1: [], 10: []}
    for run in range(args.runs):
        firsts = [first_success(env, t, np.random.default_rng([args.seed, run, k])) for k, t in enumerate(ids)]
        for k in rates:
            rates[k].append(100 * sum(1 for f in firsts if f is not None and f <= k) / len(ids))
    source = args.task_file or "own games"
    print(f"MOCK on {source}, split {args.split} ({len(ids)} games), {args.fps} fps, {args.runs} runs x 10 attempts")
    for k, values in rates.items():
        std = statistics.stdev(values) if len(values) > 1 else float("nan")
        mean = statistics.mean(values)
        print(f"S.R.@{k}: {mean:6.2f} % +- {std:5.2f}  (paper MOCK {PAPER_MOCK[k]:.2f} %)  runs {values}")


if __name__ == "__main__":
    main()
