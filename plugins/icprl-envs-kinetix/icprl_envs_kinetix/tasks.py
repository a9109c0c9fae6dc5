"""Kinetix task sets: the project's own generated levels (package data, the default, or a user's `task_file` in the
same format) and Kinetix's 74 official levels.

The own set has the splits `test` and `train`, and each of its tasks the solution the project's solver recorded, as
one solving play. The official levels form one split, `test`, with no recorded plays; they are read as data from the
installed `kinetix-env` distribution's files (found through its metadata, without importing it, since it pulls JAX),
or from a folder holding `s/`, `m/`, `l/` level files. Task ids are `<size>/<name>`: `s/h0_weak_thrust` for official
levels, `s/thrust_hop_003` for the project's own. Each split has a fixed order that interleaves sizes, and inside a
size templates, round-robin, so the first N tasks cover them evenly.

Files are untrusted: read through `read_json_file`, validated with pydantic, any error one line naming the file. The
packaged set is read once per process as an index (ids, templates, splits) and each level validated when first played,
as PHYRE's is; a user's file is validated whole when read.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from functools import cache
from importlib import metadata, resources
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

from icprl_core.protocols import InvalidAction
from icprl_core.tasks import Lazily, TaskFileError, TaskIndex, read_json_file
from icprl_core.validation import one_line

from icprl_envs_kinetix.codec import codec_for_level
from icprl_envs_kinetix.level import Level
from icprl_envs_kinetix.play import MAX_DECISIONS

ENV_NAME = "kinetix"
SIZES = ("s", "m", "l")
OWN_DATA = "levels.json.gz"

Model = TypeVar("Model", bound=BaseModel)


class OwnTask(BaseModel):
    """One generated level with its provenance and the solution the project's solver found and replay confirmed."""

    model_config = ConfigDict(frozen=True)

    task_id: str = Field(pattern=r"^[sml]/[^/]+$", description="<size>/<name>, size one of s, m, l")
    template: str
    seed: int
    split: str
    level: Level
    solution: list[list[int]] = Field(
        min_length=1, max_length=MAX_DECISIONS, description="compact action vectors, one per decision"
    )
    solution_steps: int = Field(ge=1, description="env step of the success event when the solution is replayed")
    random_success_rate: float = Field(ge=0.0, le=1.0, description="share of the generator's random rollouts won")

    _play: tuple[str, ...] = PrivateAttr(default=())

    @model_validator(mode="after")
    def _solution_fits_the_level(self) -> OwnTask:
        codec = codec_for_level(self.level)
        texts = []
        for k, vector in enumerate(self.solution):
            try:
                texts.append(codec.format(codec.from_vector(vector)))
            except InvalidAction as exc:
                raise ValueError(f"solution decision {k + 1}: {exc}") from None
        self._play = tuple(texts)
        return self

    def play(self) -> tuple[str, ...]:
        """The solution as canonical action texts, one per decision: the task's solving play (made when the task is
        validated, which checks that it fits the level)."""
        return self._play


class OwnTaskFile(BaseModel):
    generator: dict[str, object]
    tasks: list[OwnTask]

    @model_validator(mode="after")
    def _ids_are_unique(self) -> OwnTaskFile:
        twice = sorted(task_id for task_id, n in Counter(t.task_id for t in self.tasks).items() if n > 1)
        if twice:
            raise ValueError(f"task ids given more than once: {', '.join(twice[:5])}")
        return self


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
    """The level files of a folder with `s/`, `m/`, `l/` subfolders: one split, `test`; each file read when first
    played."""

    def __init__(self, level_dir: str | Path) -> None:
        self.root = Path(level_dir)
        if not all((self.root / size).is_dir() for size in SIZES):
            raise FileNotFoundError(f"{self.root} has no s/, m/, l/ level folders")
        ids = [f"{size}/{p.stem}" for size in SIZES for p in sorted((self.root / size).glob("*.json"))]
        self.index = TaskIndex(ENV_NAME, {"test": interleave(ids)})
        self._cache: dict[str, Level] = {}

    def level(self, task_id: str) -> Level:
        self.index.check(task_id)
        if task_id not in self._cache:
            self._cache[task_id] = read_model(Level, self.root / f"{task_id}.json", "level file")
        return self._cache[task_id]


class OwnLevels:
    """The project's generated level set (package data: read once per process as an index, each level validated when
    first played), or a user's file in its format (validated whole when read)."""

    def __init__(self, task_file: str | Path | None = None) -> None:
        self.task_file = task_file
        if task_file is None:
            self.index, self.tasks = _packaged()
        else:
            tasks = read_model(OwnTaskFile, task_file).tasks
            plays = {t.task_id: [t.play()] for t in tasks}
            self.index = _index([(t.task_id, t.template, t.split) for t in tasks], plays)
            self.tasks = {t.task_id: t for t in tasks}

    @property
    def file(self) -> OwnTaskFile:
        """The whole file, every task validated (for checks of the whole set)."""
        if self.task_file is None:
            return _packaged_file()
        return read_model(OwnTaskFile, self.task_file)

    def level(self, task_id: str) -> Level:
        self.index.check(task_id)
        return self.tasks[task_id].level


class _Entry(BaseModel):
    """What the index reads of a packaged task up front; the rest is validated as an `OwnTask` when it is played."""

    model_config = ConfigDict(frozen=True)

    task_id: str = Field(pattern=r"^[sml]/[^/]+$")
    template: str
    split: str


def _index(entries: list[tuple[str, str, str]], plays: Mapping[str, list[tuple[str, ...]]]) -> TaskIndex:
    """The splits (in their fixed order) of (task id, template, split) entries, with the tasks' solving plays."""
    template_of = {task_id: template for task_id, template, _ in entries}
    split_ids = {
        split: interleave([task_id for task_id, _, s in entries if s == split], template_of)
        for split in dict.fromkeys(split for _, _, split in entries)
    }
    return TaskIndex(ENV_NAME, split_ids, plays)


def read_model(model: type[Model], path: str | Path, what: str = "task file") -> Model:
    """A JSON file (plain or gzip) validated as `model`, or TaskFileError in one line naming the file."""
    data = read_json_file(path, what)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise TaskFileError(f"{what} {path}: {one_line(exc)}") from None


def _packaged_path():
    return resources.as_file(resources.files(__package__).joinpath("data", OWN_DATA))


@cache
def _packaged() -> tuple[TaskIndex, Lazily[OwnTask]]:
    """The packaged set's index and its tasks, each validated when first asked for (once per process)."""
    what = "packaged task file"
    with _packaged_path() as path:
        data = read_json_file(path, what)
    try:
        entries = [_Entry.model_validate(item) for item in data["tasks"]]
    except (KeyError, TypeError, ValidationError) as exc:
        raise TaskFileError(f"{what} {path}: not a task file of this format ({one_line(exc)})") from None
    items = {entry.task_id: item for entry, item in zip(entries, data["tasks"])}
    if len(items) != len(entries):
        raise TaskFileError(f"{what} {path}: task ids given more than once")

    def task(task_id: str) -> OwnTask:
        try:
            return OwnTask.model_validate(items[task_id])
        except ValidationError as exc:
            raise TaskFileError(f"{what} {path}: task {task_id}: {one_line(exc)}") from None

    tasks = Lazily(items, task)
    plays = Lazily(items, lambda task_id: [tasks[task_id].play()])
    return _index([(e.task_id, e.template, e.split) for e in entries], plays), tasks


@cache
def _packaged_file() -> OwnTaskFile:
    with _packaged_path() as path:
        return read_model(OwnTaskFile, path, "packaged task file")
