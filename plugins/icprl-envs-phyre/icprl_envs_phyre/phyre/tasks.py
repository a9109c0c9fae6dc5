"""Task sets: the project's generated set (package data) and scene files in the reference schema, with their splits.

Splits (SPEC §5, §6), per fold F: `cross-test` holds 5 whole templates (fold F holds templates 5F..5F+4 in a seeded
permutation), `within-test` 20% of the tasks of every template (seeded per fold), `test` their union, each task once
(DeepPHY ran the two setups separately, so 100 tasks appear in both), `train` the rest. Every split's order
interleaves templates round-robin, so its first N tasks cover them evenly.

Solving plays: a packaged task's `solving_actions` (the cells and radii our solver found) as `Cell: N, Radius: R`; a
reference task's stable solutions (PHYRE's continuous balls) as `{"x", "y", "r"}`, those our Box2D run also solves
(99.7% of them: the rest are where the two engines part), checked when a task's solutions are first asked for.

Loading: the packaged set is read once per process as an index (each task's id, template and solving actions, taken
from the raw JSON), and a task is validated when it is first used (then kept): validating all 2,500 scenes up front
took most of a short run's time. A user's task file is validated whole at load, so that its errors come at once, in
one line.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from icprl_core.tasks import Lazily, Play, TaskFileError, TaskIndex, UnknownSplit, read_json_file
from icprl_core.validation import first_error

from icprl_envs_phyre.phyre.codec import BallAction, CellAction, PhyreCodec
from icprl_envs_phyre.phyre.scene import Task
from icprl_envs_phyre.phyre.simulator import TaskSimulator

ENV = "phyre"
TASK_SET_FILE = "data/tasks.json.gz"
SPLITS = ("train", "test", "within-test", "cross-test", "all")
FOLDS = 5
CROSS_TEMPLATES = 5
WITHIN_SHARE = 0.2
SPLIT_SEED = 20250101


def task_set(task_file: str | Path | None = None, fold: int = 0) -> tuple[TaskIndex, Mapping[str, Task]]:
    """The task index (splits of the fold, solving plays) and the tasks by id, of the packaged set or a task file;
    built once per (file version, fold) in a process, so that envs built alike share them."""
    if not 0 <= fold < FOLDS:
        raise ValueError(f"fold must be in 0..{FOLDS - 1}, got {fold}")
    return _task_set(*(_file_version(task_file) if task_file is not None else (None, None)), fold)


@lru_cache(maxsize=8)
def _task_set(path: Path | None, version: int | None, fold: int) -> tuple[TaskIndex, Mapping[str, Task]]:
    table = packaged_table() if path is None else _file_table(path, version)
    splits = {split: split_ids(table.templates, split, fold) for split in SPLITS}
    return TaskIndex(ENV, splits, solving_plays(table)), table.tasks


@dataclass(frozen=True)
class TaskTable:
    """A task set as an index: each task's template (in file order) and recorded solving actions (cell, radius), and
    the tasks by id, a packaged one validated on first use."""

    templates: Mapping[str, str]
    solving_actions: Mapping[str, list[tuple[int, int]]]
    tasks: Mapping[str, Task]

    @classmethod
    def of(cls, tasks: Iterable[Task]) -> TaskTable:
        """The table of tasks already validated (a task file's)."""
        by_id = {task.task_id: task for task in tasks}
        return cls(
            {t: task.template for t, task in by_id.items()},
            {t: list(task.solving_actions) for t, task in by_id.items()},
            by_id,
        )


def lazy_tasks(items: Mapping[str, tuple[int, dict]], what: str) -> Lazily[Task]:
    """Tasks by id from their raw JSON items (task id -> (position in the file, item)), each validated when first
    asked for and then kept."""

    def task(task_id: str) -> Task:
        position, item = items[task_id]
        try:
            return parse_task(position, item)
        except ValueError as exc:
            raise TaskFileError(f"{what}: {exc}") from None

    return Lazily(items, task)


@lru_cache(maxsize=1)
def packaged_table() -> TaskTable:
    """The index of the project's generated task set shipped with the package (its tasks validated on first use)."""
    what = "packaged task set"
    with resources.as_file(resources.files("icprl_envs_phyre.phyre").joinpath(TASK_SET_FILE)) as path:
        raw = read_json_file(path, what)
    templates, actions, items = {}, {}, {}
    for position, item in enumerate(raw):
        task_id = item["task_id"]
        if task_id in items:
            raise TaskFileError(f"{what}: task ids must be unique within a task file")
        templates[task_id] = item["template"]
        actions[task_id] = [(cell, radius) for cell, radius in item.get("solving_actions", ())]
        items[task_id] = (position, item)
    return TaskTable(templates, actions, lazy_tasks(items, what))


def packaged_tasks() -> tuple[Task, ...]:
    """Every task of the packaged set, validated (all 2,500: for checks of the whole set, a few seconds)."""
    tasks = packaged_table().tasks
    return tuple(tasks[task_id] for task_id in tasks)


def load_task_file(path: str | Path) -> tuple[Task, ...]:
    """Tasks from a JSON (or gzip JSON) list in the reference schema; reference solutions become known solutions."""
    return _load_task_file(*_file_version(path))


def _file_version(path: str | Path) -> tuple[Path, int | None]:
    """The cache key of a file: its resolved path and modification time (None where it cannot be read: then
    `read_json_file` says why)."""
    path = Path(path).resolve()
    try:
        return path, path.stat().st_mtime_ns
    except OSError:
        return path, None


@lru_cache(maxsize=4)
def _load_task_file(path: Path, version: int | None) -> tuple[Task, ...]:
    """Cached per file version: envs built for the same file share its parsed tasks."""
    raw = read_json_file(path)
    try:
        return tuple(parse_tasks(raw))
    except ValueError as exc:
        raise TaskFileError(f"task file {path}: {exc}") from None


@lru_cache(maxsize=4)
def _file_table(path: Path, version: int | None) -> TaskTable:
    return TaskTable.of(_load_task_file(path, version))


def parse_tasks(raw: object) -> list[Task]:
    """Validated tasks of a decoded task file; a ValueError in one line names the first task that is wrong."""
    if not isinstance(raw, list):
        raise ValueError("a task file holds a JSON list of task objects")
    tasks = [parse_task(index, item) for index, item in enumerate(raw)]
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        raise ValueError("task ids must be unique within a task file")
    return tasks


def parse_task(index: int, item: object) -> Task:
    """One validated task, the `index`-th of its file; a ValueError in one line names it when it is wrong."""
    if not isinstance(item, dict):
        raise ValueError(f"task {index} is not a JSON object")
    reference = item.get("reference")
    if isinstance(reference, dict) and not item.get("solutions"):
        item = {**item, "solutions": reference.get("stable_solutions", [])}
    try:
        return Task.model_validate(item)
    except ValidationError as exc:
        raise ValueError(f"task {index} ({str(item.get('task_id'))[:20]!r}): {first_error(exc)}") from None


def split_ids(tasks: Iterable[Task] | Mapping[str, str], split: str, fold: int = 0) -> list[str]:
    """The ids of a split of these tasks (or of a mapping task id -> template) for a fold, in the split's fixed
    round-robin order."""
    if split not in SPLITS:
        raise UnknownSplit(ENV, split, SPLITS)
    if not 0 <= fold < FOLDS:
        raise ValueError(f"fold must be in 0..{FOLDS - 1}, got {fold}")
    templates_of = tasks if isinstance(tasks, Mapping) else {task.task_id: task.template for task in tasks}
    by_template: dict[str, list[str]] = defaultdict(list)
    for task_id, template in templates_of.items():
        by_template[template].append(task_id)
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


def solving_plays(table: TaskTable) -> Lazily[list[Play]]:
    """The solving plays of each task, worked out when first asked for: the recorded cell actions as texts, or
    else the reference solutions our engine also solves (a simulation each)."""
    codec = PhyreCodec()

    def plays(task_id: str) -> list[Play]:
        recorded = table.solving_actions[task_id]
        if recorded:  # our solver's record; benchmarks/phyre_taskset.py re-simulates them
            return [(codec.format(CellAction(cell=c, radius=r)),) for c, r in recorded]
        task = table.tasks[task_id]
        simulator = TaskSimulator(task)
        texts = [codec.format(BallAction(x=x, y=y, r=r)) for x, y, r in task.solutions]
        return [(t,) for t in texts if simulator.evaluate(codec.parse(t).normalized()).solved]

    return Lazily(table.templates, plays)
