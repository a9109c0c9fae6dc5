"""Builds the `phyre` task set: `python -m icprl_envs_phyre.phyre.build_tasks [--templates ...] [--workers N]`.

Deterministic (every candidate is seeded by template and candidate number), resumable (one JSON-lines shard per
template under `--work`; a rerun continues where a shard stops) and parallel (templates are independent; `--workers`
spreads them over processes). `--pack` writes the accepted tasks of all shards to the package data file.

A candidate task is kept when (1) it does not solve without the ball, (2) one of the 512 discretized actions solves it
(found by `solver.scan_discrete`, whose solutions are recorded), and (3) its estimated discrete solve share is at most
`EASY_FACTOR` times what PHYRE's template rate predicts (reference README table), so no template is far easier than
PHYRE's. Each kept task also records PHYRE's random-valid solve rate over `CONTINUOUS` continuous actions, so the
template's rate can be compared with PHYRE's. A template stops after `MAX_CANDIDATES` candidates, or after
`GIVE_UP_AFTER` when none was kept.
"""

from __future__ import annotations

import argparse
import gzip
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.solver import random_valid_rate, scan_discrete
from icprl_envs_phyre.phyre.templates import TEMPLATES

SEED = 2024
TASKS_PER_TEMPLATE = 100
MAX_CANDIDATES = 1200
GIVE_UP_AFTER = 25  # candidates without a single kept task: the template's layouts are not solvable
DISCRETE_SAMPLE = 128
CONTINUOUS = 16
VALID_SHARE = 0.6  # share of the 512 discrete actions that are valid in a typical scene
EASY_FACTOR = 4.0
PACKAGE_DATA = Path(__file__).parent / "data" / "tasks.json.gz"

# PHYRE's mean random-valid solve rate per ball template (shared/reference/phyre/README.md, all 100 tasks).
PHYRE_RATES = {
    "00000": 0.0906, "00001": 0.0416, "00002": 0.0396, "00003": 0.0309, "00004": 0.0233, "00005": 0.0248,
    "00006": 0.0186, "00007": 0.0240, "00008": 0.0143, "00009": 0.0041, "00010": 0.0172, "00011": 0.0055,
    "00012": 0.0197, "00013": 0.0124, "00014": 0.0048, "00015": 0.0050, "00016": 0.0052, "00017": 0.0044,
    "00018": 0.0031, "00019": 0.0029, "00020": 0.0020, "00021": 0.0011, "00022": 0.0017, "00023": 0.0018,
    "00024": 0.0007,
}  # fmt: skip


def max_share(template_id: str) -> float:
    """The easiest discrete solve share a task of this template may have."""
    return max(EASY_FACTOR * VALID_SHARE * PHYRE_RATES[template_id], 2.0 / DISCRETE_SAMPLE)


def judge(template_id: str, candidate: int, params: dict) -> dict:
    """One candidate's record: the accepted task with its solutions and statistics, or why it was rejected."""
    template = TEMPLATES[template_id]
    record: dict = {"candidate": candidate, "params": params}
    task = template.task(params, 0)
    if task is None:
        return {**record, "rejected": "unsound parameters"}
    simulator = TaskSimulator(task)
    if simulator.evaluate(None).solved:
        return {**record, "rejected": "solved without the ball"}
    rng = np.random.default_rng([SEED, int(template_id), candidate])
    scan = scan_discrete(simulator, rng, DISCRETE_SAMPLE)
    record["discrete"] = {"sampled": scan.sampled, "valid": scan.sampled_valid, "solved": scan.sampled_solved,
                          "tried": scan.tried, "simulations": scan.simulations}  # fmt: skip
    if not scan.solutions:
        return {**record, "rejected": "no discretized action solves it"}
    if scan.share > max_share(template_id):
        return {**record, "rejected": f"too easy: discrete share {scan.share:.3f} > {max_share(template_id):.3f}"}
    solved, valid, drawn = random_valid_rate(simulator, rng, CONTINUOUS)
    record["continuous"] = {"solved": solved, "valid": valid, "drawn": drawn}
    record["task"] = {
        **json.loads(task.model_dump_json()),
        "solutions": [list(a.normalized()) for a in scan.solutions],
        "solving_actions": [[a.cell, a.radius] for a in scan.solutions],
    }
    return record


def build_template(template_id: str, work: Path, wanted: int = TASKS_PER_TEMPLATE) -> tuple[str, int, int]:
    """Extend the template's shard until it holds `wanted` tasks or its candidates run out; (id, kept, looked at)."""
    shard = work / f"{template_id}.jsonl"
    done = _read_shard(shard)
    kept = sum("task" in r for r in done)
    start = len(done)
    with shard.open("a") as out:
        for candidate, params in enumerate(TEMPLATES[template_id].candidates(SEED)):
            if kept >= wanted or candidate >= MAX_CANDIDATES or (kept == 0 and candidate >= GIVE_UP_AFTER):
                break
            if candidate < start:
                continue
            record = judge(template_id, candidate, params)
            kept += "task" in record
            out.write(json.dumps(record) + "\n")
            out.flush()
            done.append(record)
    return template_id, kept, len(done)


def _read_shard(shard: Path) -> list[dict]:
    """The complete records of a shard; a last line cut short by an interrupted run is dropped from the file."""
    if not shard.exists():
        return []
    lines = shard.read_text().splitlines()
    records = []
    for line in lines:
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
    if len(records) < len(lines) or not shard.read_text().endswith("\n"):
        shard.write_text("".join(json.dumps(r) + "\n" for r in records))
    return records


def pack(work: Path, target: Path = PACKAGE_DATA) -> int:
    """Write the kept tasks of every shard, numbered per template in candidate order, to the package data file."""
    tasks = []
    for shard in sorted(work.glob("*.jsonl")):
        kept = [record for record in _read_shard(shard) if "task" in record]
        for index, record in enumerate(kept[:TASKS_PER_TEMPLATE]):
            task = record["task"]
            stats = {"discrete": record["discrete"], "continuous": record["continuous"]}
            tasks.append({**task, "task_id": f"{task['template']}:{index:03d}", "stats": stats})
    target.parent.mkdir(parents=True, exist_ok=True)
    with gzip.GzipFile(target, "wb", mtime=0) as fh:
        fh.write(json.dumps(tasks, separators=(",", ":")).encode())
    return len(tasks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--templates", default=",".join(TEMPLATES), help="comma-separated template ids")
    parser.add_argument("--work", type=Path, default=Path("build/phyre_tasks"), help="folder of resumable shards")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--tasks", type=int, default=TASKS_PER_TEMPLATE, help="tasks per template")
    parser.add_argument("--pack", action="store_true", help="only pack the shards into the package data file")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    if not args.pack:
        ids = [t for t in args.templates.split(",") if t]
        start = time.perf_counter()
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            for template_id, kept, looked in pool.map(build_template, ids, [args.work] * len(ids),
                                                      [args.tasks] * len(ids)):  # fmt: skip
                print(f"{template_id}: {kept} tasks kept of {looked} candidates "
                      f"({time.perf_counter() - start:.0f} s)", flush=True)  # fmt: skip
    print(f"packed {pack(args.work)} tasks into {PACKAGE_DATA}")


if __name__ == "__main__":
    main()
