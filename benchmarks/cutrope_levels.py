"""The shipped `cutrope` task set checked in full: every recorded solution solves its level when replayed through the
env, and waiting alone (ten of the longest sleeps, 50 s) solves none. Optionally the solver is rerun on each level.

Baseline: the issue's requirement, 88 of 88 levels solved by their recorded solution and 0 of 88 by waiting.

    nice -n 15 python benchmarks/cutrope_levels.py [--solver]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from icprl_envs_cutrope.env import CutRopeEnv
from icprl_envs_cutrope.solver import solve

WAIT = "[sleep(seconds=5)]"


def play(env: CutRopeEnv, task_id: str, actions: list[str]) -> bool:
    env.reset(options={"task_id": task_id})
    for text in actions:
        _, _, terminated, truncated, info = env.step(text)
        if not info["valid"]:
            return False
        if terminated or truncated:
            return bool(info["solved"])
    return False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", action="store_true", help="also rerun the solver on every level")
    args = parser.parse_args()
    env = CutRopeEnv(record_keyframes=False)
    ids = env.task_ids()
    start = time.perf_counter()
    solved = [t for t in ids if any(play(env, t, list(p)) for p in env.solutions(t))]
    by_waiting = [t for t in ids if play(env, t, [WAIT] * env.protocol.max_steps_per_attempt)]
    lengths = Counter(len(p) for t in ids for p in env.solutions(t))
    print(f"levels: {len(ids)}; boxes: {dict(Counter(t.split('-')[0] for t in ids))}")
    print(f"recorded solutions that solve: {len(solved)}/{len(ids)} (baseline {len(ids)}/{len(ids)})")
    print(f"levels solved by waiting alone: {len(by_waiting)}/{len(ids)} (baseline 0/{len(ids)}) {by_waiting}")
    print(f"solution lengths (actions: levels): {dict(sorted(lengths.items()))}")
    if args.solver:
        found = sum(solve(env._levels[t]) is not None for t in ids)
        print(f"solver rerun finds a solution: {found}/{len(ids)}")
    print(f"took {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
