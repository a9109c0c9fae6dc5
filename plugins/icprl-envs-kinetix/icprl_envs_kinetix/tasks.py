"""Kinetix task sets: the project's own generated levels (package data, the default) and Kinetix's 74 official levels.

The official levels are read as data from the installed `kinetix-env` distribution's files (found through its
metadata, without importing it, since it pulls JAX), or from a folder holding `s/`, `m/`, `l/` level files.
Task ids are `<size>/<name>`: `s/h0_weak_thrust` for official levels, `s/thrust_hop_003` for the project's own.
Each split has a fixed order that interleaves sizes, and inside a size templates, round-robin, so the first N tasks
cover them evenly.
"""

from __future__ import annotations

import gzip
import json
from functools import cache
from importlib import metadata, resources
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from icprl_envs_kinetix.level import Level, load_level

SIZES = ("s", "m", "l")
OWN_DATA = "levels.json.gz"


class OwnTask(BaseModel):
    """One generated level with its provenance and the solution the project's solver found and replay confirmed."""

    model_config = ConfigDict(frozen=True)

    task_id: str
    template: str
    seed: int
    split: str
    level: Level
    solution: list[list[int]] = Field(description="compact action vectors, one per decision")
    solution_steps: int = Field(ge=1, description="env step of the success event when the solution is replayed")
    random_success_rate: float = Field(ge=0.0, le=1.0, description="share of the generator's random rollouts won")


class OwnTaskFile(BaseModel):
    generator: dict[str, object]
    tasks: list[OwnTask]


def round_robin(groups: list[list[str]]) -> list[str]:
    """The first of every group, then the second of every group, and so on."""
    out: list[str] = []
    for k in range(max((len(group) for group in groups), default=0)):
        out.extend(group[k] for group in groups if k < len(group))
    return out


def interleave(ids: list[str], template_of: dict[str, str] | None = None) -> list[str]:
    """Round-robin over sizes (s, m, l); inside a size, round-robin over templates when there are any."""
    by_size = []
    for size in SIZES:
        members = [i for i in ids if i.split("/", 1)[0] == size]
        templates = list(dict.fromkeys((template_of or {}).get(i, "") for i in members))
        by_size.append(round_robin([[i for i in members if (template_of or {}).get(i, "") == t] for t in templates]))
    return round_robin(by_size)


def official_level_dir() -> Path | None:
    """`kinetix/levels` of an installed `kinetix-env` distribution, located through its metadata, or None."""
    try:
        dist = metadata.distribution("kinetix-env")
    except metadata.PackageNotFoundError:
        return None
    path = Path(str(dist.locate_file("kinetix/levels")))
    return path if path.is_dir() else None


class OfficialLevels:
    """The level files of a folder with `s/`, `m/`, `l/` subfolders, read lazily."""

    def __init__(self, level_dir: str | Path) -> None:
        self.root = Path(level_dir)
        if not all((self.root / size).is_dir() for size in SIZES):
            raise FileNotFoundError(f"{self.root} has no s/, m/, l/ level folders")
        ids = [f"{size}/{p.stem}" for size in SIZES for p in sorted((self.root / size).glob("*.json"))]
        self.ids = interleave(ids)
        self._cache: dict[str, Level] = {}

    def task_ids(self, split: str) -> list[str]:
        if split not in ("test", "train"):
            raise KeyError(f"unknown split {split!r}: the official levels form one split, 'test'")
        return list(self.ids) if split == "test" else []

    def level(self, task_id: str) -> Level:
        if task_id not in self._cache:
            if task_id not in self.ids:
                raise KeyError(f"unknown official Kinetix level {task_id!r}")
            self._cache[task_id] = load_level(self.root / f"{task_id}.json")
        return self._cache[task_id]


class OwnLevels:
    """The project's generated level set, shipped as gzipped JSON package data."""

    def __init__(self, path: str | Path | None = None) -> None:
        self.file = _read_own(str(path) if path else None)
        self.tasks = {t.task_id: t for t in self.file.tasks}

    def task_ids(self, split: str) -> list[str]:
        ids = [t.task_id for t in self.file.tasks if t.split == split]
        if not ids:
            raise KeyError(f"unknown split {split!r}; splits: {sorted({t.split for t in self.file.tasks})}")
        return interleave(ids, {t.task_id: t.template for t in self.file.tasks})

    def level(self, task_id: str) -> Level:
        if task_id not in self.tasks:
            raise KeyError(f"unknown Kinetix task {task_id!r}")
        return self.tasks[task_id].level


@cache
def _read_own(path: str | None) -> OwnTaskFile:
    if path is None:
        raw = resources.files(__package__).joinpath("data", OWN_DATA).read_bytes()
    else:
        raw = Path(path).read_bytes()
    return OwnTaskFile.model_validate(json.loads(gzip.decompress(raw)))
