"""The packaged `phyre` task set, checked task by task and summarized per template against PHYRE.

For every task: the scene without a ball must not solve, and every recorded solution must solve again (the
simulator confirms the builder's record). Per template: tasks built, mean recorded solutions, the share of the 512
discrete actions that solve (estimated from the builder's sample), and PHYRE's random-valid solve rate measured on
our tasks next to PHYRE's own (baseline: the reference README table), from the statistics the builder stored.

    nice -n 15 python benchmarks/phyre_taskset.py [--all-solutions]
"""

from __future__ import annotations

import argparse
import gzip
import json
from collections import defaultdict

from icprl_envs_phyre.phyre.build_tasks import PACKAGE_DATA, PHYRE_RATES
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import packaged_tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all-solutions", action="store_true", help="re-simulate every recorded solution")
    args = parser.parse_args()
    tasks = packaged_tasks()
    problems = []
    per_template = defaultdict(lambda: {"tasks": 0, "solutions": 0})
    for task in tasks:
        simulator = TaskSimulator(task)
        row = per_template[task.template]
        row["tasks"] += 1
        row["solutions"] += len(task.solutions)
        if simulator.evaluate(None).solved:
            problems.append(f"{task.task_id}: solved without the ball")
        for action in task.solutions if args.all_solutions else task.solutions[:1]:
            if not simulator.evaluate(tuple(action)).solved:
                problems.append(f"{task.task_id}: recorded solution {action} does not solve")
    stats = _pooled_stats()
    header = ("template", "tasks", "solutions", "discrete share", "random-valid ours", "PHYRE")
    print(" ".join(f"{h:>{w}}" for h, w in zip(header, (8, 5, 9, 14, 17, 7))))
    for template in sorted(per_template):
        row, s = per_template[template], stats.get(template, {})
        share = s["d_solved"] / s["d_sampled"] if s.get("d_sampled") else float("nan")
        ours = s["c_solved"] / s["c_valid"] if s.get("c_valid") else float("nan")
        print(f"{template:>8} {row['tasks']:>5} {row['solutions'] / row['tasks']:>9.1f} {100 * share:>13.2f}% "
              f"{100 * ours:>16.2f}% {100 * PHYRE_RATES[template]:>6.2f}%")  # fmt: skip
    print(f"{len(tasks)} tasks in {len(per_template)} templates; {len(problems)} problems")
    for problem in problems:
        print("  " + problem)


def _pooled_stats() -> dict[str, dict[str, int]]:
    """Pooled sample counts per template, from the statistics the builder stored with each task."""
    stats: dict[str, dict[str, int]] = defaultdict(lambda: {"d_sampled": 0, "d_solved": 0, "c_valid": 0, "c_solved": 0})
    with gzip.open(PACKAGE_DATA, "rt") as fh:
        for task in json.load(fh):
            s = stats[task["template"]]
            s["d_sampled"] += task["stats"]["discrete"]["sampled"]
            s["d_solved"] += task["stats"]["discrete"]["solved"]
            s["c_valid"] += task["stats"]["continuous"]["valid"]
            s["c_solved"] += task["stats"]["continuous"]["solved"]
    return stats


if __name__ == "__main__":
    main()
