"""The task set: the 88 generated levels and their recorded solutions (package data), or a user's own level file."""

from __future__ import annotations

import gzip
import json
from functools import cache
from importlib import resources
from pathlib import Path

from icprl_envs_cutrope.levels import Level, TaskSet

TASK_FILE = "levels.json.gz"
SPLITS = ("test",)  # DeepPHY evaluates Cut the Rope zero-shot: its levels are one test split


def read_task_set(path: str | Path | None = None) -> TaskSet:
    """A task set from `path` (a `.json` or `.json.gz` task set, or a single level object), else the shipped one."""
    if path is None:
        return _shipped()
    raw = Path(path).read_bytes()
    data = json.loads(gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw)
    if isinstance(data, dict) and "levels" in data:
        return TaskSet.model_validate(data)
    return TaskSet(levels=[Level.model_validate(data)])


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
