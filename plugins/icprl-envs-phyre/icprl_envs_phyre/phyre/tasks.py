"""Task sets: the project's generated set (package data) and scene files in the reference schema, with their splits.

Splits (SPEC §5, §6), per fold F: `cross-test` holds 5 whole templates (fold F holds templates 5F..5F+4 in a seeded
permutation), `within-test` 20% of the tasks of every template (seeded per fold), `test` their union, each task once
(DeepPHY ran the two setups separately, so 100 tasks appear in both), `train` the rest. Every split's order
interleaves templates round-robin, so its first N tasks cover them evenly.
"""

from __future__ import annotations

import gzip
import json
from collections import defaultdict
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from icprl_envs_phyre.phyre.scene import Task

TASK_SET_FILE = "data/tasks.json.gz"
SPLITS = ("train", "test", "within-test", "cross-test", "all")
FOLDS = 5
CROSS_TEMPLATES = 5
WITHIN_SHARE = 0.2
SPLIT_SEED = 20250101


def load_task_file(path: str | Path) -> tuple[Task, ...]:
    """Tasks from a JSON (or gzip JSON) list in the reference schema; reference solutions become known solutions."""
    path = Path(path).resolve()
    return _load_task_file(path, path.stat().st_mtime_ns)


@lru_cache(maxsize=4)
def _load_task_file(path: Path, mtime_ns: int) -> tuple[Task, ...]:
    """Cached per file version: envs built for the same file share its parsed tasks."""
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8") as fh:
        raw = json.load(fh)
    return tuple(parse_tasks(raw))


def parse_tasks(raw: object) -> list[Task]:
    if not isinstance(raw, list):
        raise ValueError("a task file holds a JSON list of task objects")
    tasks = []
    for item in raw:
        if not isinstance(item, dict):
            raise ValueError("every task is a JSON object")
        if "reference" in item and not item.get("solutions"):
            item = {**item, "solutions": item["reference"].get("stable_solutions", [])}
        tasks.append(Task.model_validate(item))
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        raise ValueError("task ids must be unique within a task file")
    return tasks


@lru_cache(maxsize=1)
def packaged_tasks() -> tuple[Task, ...]:
    """The project's generated task set shipped with the package."""
    data = resources.files("icprl_envs_phyre.phyre").joinpath(TASK_SET_FILE)
    with gzip.open(data.open("rb"), "rt", encoding="utf-8") as fh:
        return tuple(parse_tasks(json.load(fh)))


def split_ids(tasks: list[Task] | tuple[Task, ...], split: str, fold: int = 0) -> list[str]:
    """The ids of a split of these tasks for a fold, in the split's fixed round-robin order."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    if not 0 <= fold < FOLDS:
        raise ValueError(f"fold must be in 0..{FOLDS - 1}, got {fold}")
    by_template: dict[str, list[str]] = defaultdict(list)
    for task in tasks:
        by_template[task.template].append(task.task_id)
    templates = sorted(by_template)
    if split == "all":
        return _round_robin([sorted(by_template[t]) for t in templates])
    rng = np.random.default_rng([SPLIT_SEED, fold])
    order = [templates[i] for i in np.random.default_rng(SPLIT_SEED).permutation(len(templates))]
    first = (fold * CROSS_TEMPLATES) % max(len(order), 1)
    cross = set((order + order)[first : first + min(CROSS_TEMPLATES, len(order))])
    within, train, cross_ids, test = [], [], [], []
    for template in templates:
        ids = sorted(by_template[template])
        chosen = set(rng.permutation(len(ids))[: round(WITHIN_SHARE * len(ids))].tolist())
        within.append([t for i, t in enumerate(ids) if i in chosen])
        if template in cross:
            cross_ids.append(ids)
            test.append(ids)
        else:
            train.append([t for i, t in enumerate(ids) if i not in chosen])
            test.append(within[-1])
    if split == "within-test":
        return _round_robin(within)
    if split == "cross-test":
        return _round_robin(cross_ids)
    if split == "train":
        return _round_robin(train)
    return _round_robin(test)


def _round_robin(groups: list[list[str]]) -> list[str]:
    out = []
    for i in range(max((len(g) for g in groups), default=0)):
        out.extend(g[i] for g in groups if i < len(g))
    return out
