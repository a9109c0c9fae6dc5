"""MOCK difficulty of Kinetix: DeepPHY's uniform-random agent (`codec.mock`, one draw per decision) over a task set,
R runs, success rate per size and overall with its baseline (the paper's MOCK on Kinetix: 21.40 %; real Kinetix's
MOCK on the official levels: 19.23 %; the project's target for its own set: 12-32 %).

    python benchmarks/kinetix_mock.py [--runs 3] [--task-set own|official] [--level-dir PATH] [--seed 0]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict

import numpy as np

from icprl_envs_kinetix.env import KinetixEnv

PAPER_MOCK = 0.2140
REAL_OFFICIAL_MOCK = {"s": 0.3167, "m": 0.3319, "l": 0.0775, "all": 0.1923}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--task-set", default="own", choices=["own", "official"])
    parser.add_argument("--level-dir", "--wheel", dest="level_dir")
    parser.add_argument("--split", default="test")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = KinetixEnv(task_set=args.task_set, level_dir=args.level_dir, record_keyframes=False)
    ids = env.task_ids(args.split)
    started = time.perf_counter()
    per_run: list[dict[str, list[bool]]] = []
    for run in range(args.runs):
        solved: dict[str, list[bool]] = defaultdict(list)
        for index, task_id in enumerate(ids):
            rng = np.random.default_rng([args.seed, run, index])
            env.reset(seed=args.seed, options={"task_id": task_id})
            info = {"solved": False}
            for _ in range(env.protocol.max_steps_per_attempt):
                _, _, terminated, truncated, info = env.step(env.codec.mock(rng, []))
                if terminated or truncated:
                    break
            solved[task_id.split("/")[0]].append(bool(info["solved"]))
        per_run.append(solved)

    def rate(solved, size=None):
        values = [v for s, vs in solved.items() if size in (None, s) for v in vs]
        return sum(values) / len(values)

    print(f"MOCK on kinetix ({args.task_set}, split {args.split}, {len(ids)} tasks, {args.runs} runs)")
    for size in ("s", "m", "l", None):
        rates = [rate(r, size) for r in per_run]
        sd = statistics.stdev(rates) if len(rates) > 1 else float("nan")
        name = size or "all"
        baseline = REAL_OFFICIAL_MOCK[name] if args.task_set == "official" else (PAPER_MOCK if size is None else None)
        count = sum(len(v) for s, v in per_run[0].items() if size in (None, s))
        note = f"  baseline {baseline:.2%}" if baseline is not None else ""
        print(f"  {name:3s} ({count:2d} tasks): S.R. {statistics.mean(rates):.2%} ± {sd:.2%}{note}")
    if args.task_set == "own":
        print(f"  target for the own set: 12% to 32% overall (paper's MOCK {PAPER_MOCK:.2%})")
    print(f"time {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
