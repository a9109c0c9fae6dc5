"""The task set: the shipped levels (88 test, generated train) and their recorded solutions, or a user's level file."""

from __future__ import annotations

import gzip
from functools import cache
from importlib import resources
from pathlib import Path

from pydantic import ValidationError

from icprl_core.tasks import TaskFileError, TaskIndex, read_json_file
from icprl_core.validation import first_error

from icprl_envs_cutrope.levels import Level, TaskSet

TASK_FILE = "levels.json.gz"


def read_task_set(path: str | Path | None = None) -> TaskSet:
    """A task set from `path` (a `.json` or `.json.gz` task set, or a single level object), else the shipped one;
    a file that cannot be read or is not a valid task set is a TaskFileError in one line naming it."""
    if path is None:
        return _shipped()
    data = read_json_file(path)
    try:
        if isinstance(data, dict) and "levels" in data:
            return TaskSet.model_validate(data)
        return TaskSet(levels=[Level.model_validate(data)])
    except ValidationError as exc:
        raise TaskFileError(f"task file {path}: {first_error(exc)}") from None


def task_index(task_set: TaskSet) -> TaskIndex:
    """The splits of a task set, each in round-robin box order, with each level's recorded solutions as plays.
    `test` holds `levels`; `train` holds `train_levels`, where there are any (a user's file may have none)."""
    splits = {"test": [level.id for level in round_robin(task_set.levels)]}
    if task_set.train_levels:
        splits["train"] = [level.id for level in round_robin(task_set.train_levels)]
    plays: dict[str, list[tuple[str, ...]]] = {}
    for solution in task_set.solutions:
        plays.setdefault(solution.level_id, []).append(tuple(solution.actions))
    return TaskIndex("cutrope", splits, plays)


@cache
def _shipped() -> TaskSet:
    raw = resources.files(__package__).joinpath("data", TASK_FILE).read_bytes()
    return TaskSet.model_validate_json(gzip.decompress(raw))


def round_robin(levels: list[Level]) -> list[Level]:
    """Interleave the boxes (box1-01, box2-01, ..., box1-02, ...) so that the first N levels cover them evenly."""
    boxes: dict[int, list[Level]] = {}
    for level in levels:
        boxes.setdefault(level.box, []).append(level)
    queues = [boxes[b] for b in sorted(boxes)]
    order, k = [], 0
    while any(k < len(q) for q in queues):
        order += [q[k] for q in queues if k < len(q)]
        k += 1
    return order
