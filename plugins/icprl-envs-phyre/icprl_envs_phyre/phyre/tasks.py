"""Task sets: the project's generated set (package data) and scene files in the reference schema, with their splits.

Splits (SPEC §5, §6), per fold F: `cross-test` holds 5 whole templates (fold F holds templates 5F..5F+4 in a seeded
permutation), `within-test` 20% of the tasks of every template (seeded per fold), `test` their union, each task once
(DeepPHY ran the two setups separately, so 100 tasks appear in both), `train` the rest. Every split's order
interleaves templates round-robin, so its first N tasks cover them evenly.

Solving plays: a packaged task's `solving_actions` (the cells and radii our solver found) as `Cell: N, Radius: R`; a
reference task's stable solutions (PHYRE's continuous balls) as `{"x", "y", "r"}`, those our Box2D run also solves
(99.7% of them: the rest are where the two engines part), checked when a task's solutions are first asked for.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Mapping
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from icprl_core.tasks import Play, TaskFileError, TaskIndex, UnknownSplit, read_json_file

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
    tasks = packaged_tasks() if path is None else _load_task_file(path, version)
    by_id = {task.task_id: task for task in tasks}
    return TaskIndex(ENV, {split: split_ids(tasks, split, fold) for split in SPLITS}, _Plays(by_id)), by_id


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


@lru_cache(maxsize=1)
def packaged_tasks() -> tuple[Task, ...]:
    """The project's generated task set shipped with the package."""
    with resources.as_file(resources.files("icprl_envs_phyre.phyre").joinpath(TASK_SET_FILE)) as path:
        return tuple(parse_tasks(read_json_file(path, "packaged task set")))


def parse_tasks(raw: object) -> list[Task]:
    """Validated tasks of a decoded task file; a ValueError in one line names the first task that is wrong."""
    if not isinstance(raw, list):
        raise ValueError("a task file holds a JSON list of task objects")
    tasks = []
    for index, item in enumerate(raw):
        if not isinstance(item, dict):
            raise ValueError(f"task {index} is not a JSON object")
        reference = item.get("reference")
        if isinstance(reference, dict) and not item.get("solutions"):
            item = {**item, "solutions": reference.get("stable_solutions", [])}
        try:
            tasks.append(Task.model_validate(item))
        except ValidationError as exc:
            raise ValueError(f"task {index} ({str(item.get('task_id'))[:20]!r}): {_first_error(exc)}") from None
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        raise ValueError("task ids must be unique within a task file")
    return tasks


def _first_error(exc: ValidationError) -> str:
    error = exc.errors()[0]
    where = ".".join(map(str, error["loc"]))
    more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    return f"{where + ': ' if where else ''}{error['msg']}{more}"


def split_ids(tasks: list[Task] | tuple[Task, ...], split: str, fold: int = 0) -> list[str]:
    """The ids of a split of these tasks for a fold, in the split's fixed round-robin order."""
    if split not in SPLITS:
        raise UnknownSplit(ENV, split, SPLITS)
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


class _Plays(Mapping[str, list[Play]]):
    """The solving plays of each task, worked out when first asked for (the reference ones cost a simulation each)."""

    _codec = PhyreCodec()

    def __init__(self, by_id: Mapping[str, Task]) -> None:
        self._by_id = by_id
        self._plays: dict[str, list[Play]] = {}

    def __getitem__(self, task_id: str) -> list[Play]:
        if task_id not in self._plays:
            self._plays[task_id] = self._solving_plays(self._by_id[task_id])
        return self._plays[task_id]

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_id)

    def __len__(self) -> int:
        return len(self._by_id)

    def _solving_plays(self, task: Task) -> list[Play]:
        if task.solving_actions:  # our solver's record; benchmarks/phyre_taskset.py re-simulates them
            return [(self._codec.format(CellAction(cell=c, radius=r)),) for c, r in task.solving_actions]
        simulator = TaskSimulator(task)
        texts = [self._codec.format(BallAction(x=x, y=y, r=r)) for x, y, r in task.solutions]
        return [(t,) for t in texts if simulator.evaluate(self._codec.parse(t).normalized()).solved]
