"""MOCK difficulty of `cutrope`: S.R. of DeepPHY's random agent (a uniform choice among unused pins, active pins, air
cushions and present bubbles, one per step) over the shipped levels, R runs, as `icprl bench --policy mock` plays it;
overall and per box, whose difficulty should rise from box 1 to box 5 (the builder's BOX_TARGETS).

Baseline: the paper's MOCK row for Cut the Rope, 11.36 %; the issue's target band is 5 % to 20 %.
The same figure comes from `icprl bench --env cutrope --policy mock --runs 3`; this script plays the episodes with
the codec's MOCK sampler directly, with the runner's seed derivation, so it needs nothing but the env.

    nice -n 15 python benchmarks/cutrope_mock.py [--runs 3] [--seed 0]
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from icprl_core.seeds import derive_seed, episode_seed
from icprl_envs_cutrope.env import CutRopeEnv

PAPER_MOCK = 0.1136


def episode(env: CutRopeEnv, task_id: str, seed: int) -> bool:
    env.reset(seed=seed, options={"task_id": task_id})
    for s in range(env.protocol.max_steps_per_attempt):
        rng = np.random.default_rng(derive_seed(seed, "decision", 1, s))
        _, _, terminated, truncated, info = env.step(env.codec.mock(rng, []))
        if terminated or truncated:
            return bool(info["solved"])
    return False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = CutRopeEnv(record_keyframes=False)
    ids = env.task_ids()
    boxes = sorted({t.split("-")[0] for t in ids})
    rates, per_box = [], {b: [] for b in boxes}
    for run in range(args.runs):
        wins = {t: episode(env, t, episode_seed(args.seed, run, "cutrope", t)) for t in ids}
        rates.append(sum(wins.values()) / len(ids))
        for b in boxes:
            per_box[b] += [won for t, won in wins.items() if t.split("-")[0] == b]
        print(f"run {run}: S.R. {rates[-1]:.2%} ({sum(wins.values())}/{len(ids)})", flush=True)
    std = statistics.stdev(rates) if len(rates) > 1 else float("nan")
    print(f"MOCK S.R. over {args.runs} runs x {len(ids)} levels: {statistics.mean(rates):.2%} ± {std:.2%}")
    for b in boxes:
        print(f"  {b}: {sum(per_box[b]) / len(per_box[b]):.2%} ({sum(per_box[b])}/{len(per_box[b])} episodes)")
    print(f"baseline: the paper's MOCK on Cut the Rope, {PAPER_MOCK:.2%} (target band 5 % to 20 %)")


if __name__ == "__main__":
    main()
