"""The task set: the project's levels (package data, read once per process) or a user's `task_file`, and the env's
`TaskIndex` of them (splits in their fixed order, each level's recorded solution as one solving play).

A `task_file` is untrusted: a Science Birds / Phy-Q level file (`.xml`, as the game ships it), a task set in the
package's own JSON format (`.json` or `.json.gz`, what `build_tasks` writes), or a list of such files. Whatever is
wrong with one is a `TaskFileError` in one line naming the file.
"""

from __future__ import annotations

import gzip
from collections.abc import Sequence
from functools import cache
from importlib import resources
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from icprl_core.tasks import TaskFileError, TaskIndex, read_json_file
from icprl_core.validation import first_error

from icprl_envs_angrybirds.codec import AngryBirdsCodec, Shot
from icprl_envs_angrybirds.levels import Level, LevelError, load_science_birds_file

ENV = "angrybirds"
TASKS_FILE = "data/levels.json.gz"
TaskFile = str | Path | Sequence[str | Path]


class TaskData(BaseModel):
    """A task set: levels by id, the split orders, a recorded solution (shots from the reset) per solved level, and
    the share of MOCK rollouts that cleared each level when it was built."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    levels: dict[str, Level] = Field(min_length=1)
    splits: dict[str, list[str]]
    solutions: dict[str, list[Shot]] = Field(default_factory=dict)
    mock_estimate: dict[str, float] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _consistent(self) -> "TaskData":
        for level_id, level in self.levels.items():
            if level.id != level_id:
                raise ValueError(f"level {level_id!r} calls itself {level.id!r}")
        if "test" not in self.splits:
            raise ValueError("a task set needs a 'test' split")
        for split, ids in self.splits.items():
            unknown = [i for i in ids if i not in self.levels]
            if unknown:
                raise ValueError(f"split {split!r} names {unknown[0]!r}, which is not among the levels")
        for level_id, shots in self.solutions.items():
            if level_id not in self.levels:
                raise ValueError(f"a solution for {level_id!r}, which is not among the levels")
            if len(shots) > len(self.levels[level_id].birds):
                raise ValueError(f"the solution of {level_id!r} takes more shots than the level has birds")
        return self

    def index(self) -> TaskIndex:
        """The env's task set: each recorded solution as one play of canonical shot texts, one per bird used."""
        codec = AngryBirdsCodec()
        plays = {level_id: [tuple(codec.format(shot) for shot in shots)]
                 for level_id, shots in self.solutions.items() if shots}
        return TaskIndex(ENV, self.splits, plays)


@cache
def packaged_tasks() -> TaskData:
    """The project's levels: 34 test levels and the generated train levels (`python -m
    icprl_envs_angrybirds.build_tasks`)."""
    raw = resources.files(__package__).joinpath(TASKS_FILE).read_bytes()
    return TaskData.model_validate_json(gzip.decompress(raw))


def read_task_file(task_file: TaskFile) -> TaskData:
    """The levels of one file or several (ids unique across them; splits joined in file order)."""
    paths = [task_file] if isinstance(task_file, (str, Path)) else list(task_file)
    if not paths:
        raise TaskFileError("task_file names no files")
    levels, splits, solutions, estimate = {}, {}, {}, {}
    for path in paths:
        if not isinstance(path, (str, Path)):
            raise TaskFileError(f"task_file: {path!r} is not a file name")
        part = _read_one(Path(path))
        repeated = next((level_id for level_id in part.levels if level_id in levels), None)
        if repeated is not None:
            raise TaskFileError(f"task file {path}: level {repeated!r} is already in an earlier file")
        levels.update(part.levels)
        solutions.update(part.solutions)
        estimate.update(part.mock_estimate)
        for split, ids in part.splits.items():
            splits.setdefault(split, []).extend(ids)
    return TaskData(levels=levels, splits=splits, solutions=solutions, mock_estimate=estimate)


def _read_one(path: Path) -> TaskData:
    if path.suffix.lower() == ".xml":
        try:
            level = load_science_birds_file(path)
        except LevelError as exc:
            raise TaskFileError(str(exc)) from None
        return TaskData(levels={level.id: level}, splits={"test": [level.id]})
    data = read_json_file(path)
    try:
        return TaskData.model_validate(data)
    except ValidationError as exc:
        raise TaskFileError(f"task file {path}: {first_error(exc)}") from None
