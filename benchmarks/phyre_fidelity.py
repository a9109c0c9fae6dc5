"""Fidelity of the `phyre` simulator: share of PHYRE's known solutions of the reference dev scenes that solve in ours.

Baseline: PHYRE itself, where every stored stable and unstable solution solves (100%). Targets: >= 99% of the stable
ones, >= 95% of the unstable ones (an unstable solution is one where a half-pixel shift already fails in PHYRE).

    nice -n 15 python benchmarks/phyre_fidelity.py [--reference PATH] [--templates 00000,00001]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

from icprl_core.tasks import read_json_file
from icprl_core.testing import reference_path
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import parse_tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", default=reference_path("phyre", "ball_tasks_dev.json.gz"),
                        help="PHYRE's dev scenes (default: shared/reference/phyre/ball_tasks_dev.json.gz)")
    parser.add_argument("--templates", default="", help="comma-separated template ids (default: all)")
    args = parser.parse_args()
    if args.reference is None:
        parser.error("no shared/reference/phyre/ball_tasks_dev.json.gz here: pass --reference PATH")
    raw = read_json_file(args.reference)
    wanted = set(filter(None, args.templates.split(",")))
    raw = [r for r in raw if not wanted or r["template"] in wanted]
    tasks = parse_tasks(raw)
    counts: dict[str, dict[str, list[int]]] = defaultdict(lambda: {"stable": [0, 0], "unstable": [0, 0]})
    start, sims = time.process_time(), 0
    for item, task in zip(raw, tasks):
        simulator = TaskSimulator(task)
        for kind in ("stable", "unstable"):
            for action in item["reference"][f"{kind}_solutions"]:
                outcome = simulator.evaluate(tuple(action))
                sims += 1
                counts[task.template][kind][0] += int(outcome.solved)
                counts[task.template][kind][1] += 1
    elapsed = time.process_time() - start
    print(f"{'template':>8} {'stable solved':>16} {'unstable solved':>18}")
    total = {"stable": [0, 0], "unstable": [0, 0]}
    for template in sorted(counts):
        row = counts[template]
        for kind in total:
            total[kind][0] += row[kind][0]
            total[kind][1] += row[kind][1]
        print(f"{template:>8} {_rate(row['stable']):>16} {_rate(row['unstable']):>18}")
    print(f"{'all':>8} {_rate(total['stable']):>16} {_rate(total['unstable']):>18}")
    print("baseline (PHYRE on its own solutions): 100% / 100%; targets >= 99% stable, >= 95% unstable")
    print(f"{sims} simulations in {elapsed:.1f} s ({sims / elapsed:.0f}/s of CPU time, one core)")


def _rate(pair: list[int]) -> str:
    solved, n = pair
    return f"{solved}/{n} {100.0 * solved / max(n, 1):.1f}%"


if __name__ == "__main__":
    main()
