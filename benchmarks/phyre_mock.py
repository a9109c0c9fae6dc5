"""Difficulty of the `phyre` task set for DeepPHY's MOCK agent: S.R.@1 and S.R.@10 over the test split.

MOCK answers with a uniform cell and radius, and with DeepPHY's 10% share of unparseable answers (the core `mock`
policy with invalid_share=0.1); every answer uses an attempt, up to 10. Each (task, action) is simulated once and
remembered, since the discretized space is finite. Baseline: the paper's MOCK row, 1.50% @1 and 10.80% @10; targets
S.R.@1 in [0.75%, 3%] and S.R.@10 in [6%, 18%].

    nice -n 15 python benchmarks/phyre_mock.py [--runs 3] [--split test] [--task-file PATH]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from icprl_core.builtins.mock import NONSENSE, MockPolicy
from icprl_core.protocols import InvalidAction
from icprl_envs_phyre.phyre.codec import PhyreCodec
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import task_set

ATTEMPTS = 10


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--split", default="test")
    parser.add_argument("--fold", type=int, default=0)
    parser.add_argument("--task-file", default=None, help="a task file in the reference schema (default: packaged)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    index, by_id = task_set(args.task_file, args.fold)
    ids = index.ids(args.split)
    codec = PhyreCodec()
    policy = MockPolicy(invalid_share=0.1)
    outcomes: dict[tuple[str, str], bool] = {}
    start = time.perf_counter()
    rates = []
    for run in range(args.runs):
        solved_at = np.zeros(ATTEMPTS)
        for episode, task_id in enumerate(ids):
            simulator = None
            rng = np.random.default_rng([args.seed, run, episode])
            for attempt in range(ATTEMPTS):
                text = _mock_answer(policy, codec, rng)
                try:
                    action = codec.parse(text)
                except InvalidAction:
                    continue
                key = (task_id, codec.format(action))
                if key not in outcomes:
                    simulator = simulator or TaskSimulator(by_id[task_id])
                    outcomes[key] = simulator.evaluate(action.normalized()).solved
                if outcomes[key]:
                    solved_at[attempt:] += 1
                    break
        rates.append(solved_at / len(ids))
        print(f"run {run}: S.R.@1 {100 * rates[-1][0]:.2f}%  S.R.@10 {100 * rates[-1][-1]:.2f}%", flush=True)
    rates = np.array(rates)
    std = rates.std(axis=0, ddof=1) if len(rates) > 1 else np.zeros(ATTEMPTS)
    print(f"{len(ids)} {args.split} tasks x {args.runs} runs, {len(outcomes)} distinct simulations, "
          f"{time.perf_counter() - start:.0f} s")  # fmt: skip
    print(f"MOCK S.R.@1  {100 * rates[:, 0].mean():.2f}% ± {100 * std[0]:.2f}  (paper 1.50%, target 0.75-3%)")
    print(f"MOCK S.R.@10 {100 * rates[:, -1].mean():.2f}% ± {100 * std[-1]:.2f}  (paper 10.80%, target 6-18%)")


def _mock_answer(policy: MockPolicy, codec: PhyreCodec, rng: np.random.Generator) -> str:
    """One answer as the core MOCK policy gives it: unparseable with its invalid share, else the codec's MOCK."""
    if rng.random() < policy.invalid_share:
        return NONSENSE
    return codec.mock(rng, [])


if __name__ == "__main__":
    main()
