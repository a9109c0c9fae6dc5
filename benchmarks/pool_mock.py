"""MOCK difficulty of the pool env: DeepPHY's MOCK agent (a uniform option not yet tried in the game) over the 100
games, 3 runs, DeepPHY's success criterion; S.R.@k per run, mean and sample std, beside the paper and pooltool.

    nice -n 15 python benchmarks/pool_mock.py [--runs 3] [--games 100] [--rules deepphy]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from icprl_core.models import HistoryEntry
from icprl_envs_pool.env import PoolEnv

PAPER = {1: 2.33, 15: 48.00}  # DeepPHY's MOCK row for Pooltool
POOLTOOL = {1: 0.00, 15: 42.33}  # real pooltool, seeded rack per game, reference README


def play(env: PoolEnv, task_id: str, seed: int) -> int | None:
    """The shot (1-based) that wins the game, or None."""
    rng = np.random.default_rng(seed)
    env.reset(options={"task_id": task_id})
    history: list[HistoryEntry] = []
    for shot in range(1, env.protocol.max_attempts + 1):
        text = env.codec.mock(rng, history)
        _, reward, terminated, truncated, info = env.step(text)
        if reward > 0:
            return shot
        history.append(HistoryEntry(attempt=shot, action_text=text, valid=info["valid"], error=info["error"]))
        if terminated or truncated:
            return None
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--games", type=int, default=100)
    parser.add_argument("--rules", default="deepphy")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = PoolEnv(record_keyframes=False, rules=args.rules)
    ids = env.task_ids("test")[: args.games]
    K = env.protocol.max_attempts
    per_run = []
    for run in range(args.runs):
        wins = [play(env, task_id, seed=args.seed * 1_000_003 + 1000 * run + g) for g, task_id in enumerate(ids)]
        rates = [100.0 * sum(1 for w in wins if w is not None and w <= k) / len(ids) for k in range(1, K + 1)]
        per_run.append(rates)
        print(f"run {run}: S.R.@1 {rates[0]:.2f}%  S.R.@15 {rates[-1]:.2f}%", flush=True)
    for k in range(1, K + 1):
        vals = [r[k - 1] for r in per_run]
        std = statistics.stdev(vals) if len(vals) > 1 else float("nan")
        print(f"S.R.@{k}: {statistics.mean(vals):.2f}% (std {std:.2f})")
    print(f"baseline: paper MOCK {PAPER[1]:.2f}% @1, {PAPER[15]:.2f}% @15; pooltool {POOLTOOL[1]:.2f}% @1, "
          f"{POOLTOOL[15]:.2f}% @15; target 0-6% @1, 35-62% @15")
    print(f"({args.runs} runs x {len(ids)} games, rules={args.rules})")


if __name__ == "__main__":
    main()
