"""The pool task sets: the project's seeded 9-ball games (packaged, read once per process: `test` games 0-99, `train`
100-199, `all`) and a user's `task_file` in the same format or the reference ones (pooltool's racks `racks_*.json` as
`game-N`, single-shot layouts `single_shots_*.json` as `layout-N`). Files are read with `read_json_file` and
validated (pydantic); whatever is wrong with one is a TaskFileError line naming it."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from icprl_core.tasks import TaskFileError, TaskIndex, read_json_file
from icprl_core.validation import first_error

from icprl_envs_pool.physics import default_physics

BALL_IDS = ("cue", "1", "2", "3", "4", "5", "6", "7", "8", "9")
RACK_JITTER = 5e-4  # of R: pooltool's rack leaves ~1e-3 R gaps between neighbours; ours the same order
GAMES_FILE = "data/games.json.gz"


class PoolTask(BaseModel):
    """One task: the balls on the table at the start (ids "cue", "1".."9" -> [x, y] in metres)."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    task_id: str
    balls: dict[str, tuple[float, float]]
    seed: int | None = None
    solution: list[str] = Field(default_factory=list)

    @field_validator("balls")
    @classmethod
    def _valid_balls(cls, balls: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        phys = default_physics()
        R, w, l = phys.ball.R, phys.table.w, phys.table.l
        if "cue" not in balls or not any(b != "cue" for b in balls):
            raise ValueError("a task needs the cue ball and at least one object ball")
        for bid, (x, y) in balls.items():
            if bid not in BALL_IDS:
                raise ValueError(f"unknown ball id {bid!r}")
            if not (R <= x <= w - R and R <= y <= l - R) or not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"ball {bid} at ({x}, {y}) is not on the playing area")
        ids = list(balls)
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                if math.dist(balls[a], balls[b]) < 2 * R * (1 - 1e-9):
                    raise ValueError(f"balls {a} and {b} overlap")
        return balls


def seeded_rack(seed: int) -> dict[str, tuple[float, float]]:
    """A 9-ball diamond (1 at the foot spot, 9 in the middle, 2-8 shuffled) with seeded jitter, and the cue ball at
    pooltool's start (0.85 w, 0.23 l). numpy's PCG64 makes it independent of Python's hash seed."""
    phys = default_physics()
    R, w, l = phys.ball.R, phys.table.w, phys.table.l
    rng = np.random.Generator(np.random.PCG64(seed))
    spacing = 2 * R * (1 + 2 * RACK_JITTER)
    rows = (1, 2, 3, 2, 1)
    spots = []
    for k, count in enumerate(rows):
        y = 0.75 * l + k * spacing * math.sqrt(3) / 2
        for c in range(count):
            spots.append((w / 2 + (c - (count - 1) / 2) * spacing, y))
    others = [str(n) for n in rng.permutation(np.arange(2, 9))]
    order = ["1", others[0], others[1], others[2], "9", others[3], others[4], others[5], others[6]]
    balls = {}
    for bid, (x, y) in zip(order, spots):
        r = RACK_JITTER * R * math.sqrt(rng.random())
        ang = 2 * math.pi * rng.random()
        balls[bid] = (x + r * math.cos(ang), y + r * math.sin(ang))
    balls["cue"] = (0.85 * w, 0.23 * l)
    return dict(sorted(balls.items(), key=lambda kv: BALL_IDS.index(kv[0])))


class _Layout(BaseModel):
    """One of pooltool's single-shot layouts: the cue ball and one object ball."""

    model_config = ConfigDict(extra="ignore")

    layout: int
    cue_xy: tuple[float, float]
    obj_id: str = "1"
    obj_xy: tuple[float, float]


class _Game(BaseModel):
    """One game of a racks or games file (`task_id` defaults to `game-N`)."""

    model_config = ConfigDict(extra="ignore")

    game: int | None = None
    task_id: str | None = None
    balls: dict[str, tuple[float, float]]
    seed: int | None = None
    solution: list[str] = Field(default_factory=list)


class _TaskFile(BaseModel):
    """A task file: pooltool's single shots (`layouts`), its racks or our games (`games`), and optional splits."""

    model_config = ConfigDict(extra="ignore")

    layouts: list[_Layout] | None = None
    games: list[_Game] | None = None
    splits: dict[str, list[str]] | None = None

    def tasks(self) -> list[PoolTask]:
        """The file's tasks in its order; ValueError names the first that is not a valid table."""
        if self.layouts is not None:
            return [_task(f"layout-{x.layout}", {"cue": x.cue_xy, x.obj_id: x.obj_xy}) for x in self.layouts]
        if self.games is not None:
            return [_task(_game_id(k, g), g.balls, seed=g.seed, solution=g.solution) for k, g in enumerate(self.games)]
        raise ValueError("neither a racks/games file (`games`) nor a single-shots file (`layouts`)")


def _game_id(k: int, game: _Game) -> str:
    if game.task_id is not None:
        return game.task_id
    if game.game is None:
        raise ValueError(f"games.{k}: a game needs `game` (its number) or `task_id`")
    return f"game-{game.game}"


def _task(task_id: str, balls: dict, **fields) -> PoolTask:
    try:
        return PoolTask(task_id=task_id, balls=balls, **fields)
    except ValidationError as exc:
        raise ValueError(f"{task_id}: {first_error(exc)}") from None


@dataclass(frozen=True)
class PoolTasks:
    """A task set: its tasks by id, and the index (splits in their fixed order, the recorded solving plays)."""

    tasks: Mapping[str, PoolTask]
    index: TaskIndex


def read_task_file(path: str | Path) -> PoolTasks:
    """A reference racks file, a single-shots file, or a games file written by `build_tasks` (plain or gzip); a file
    that cannot be read or is not a valid task file is one TaskFileError line naming it."""
    data = read_json_file(path)
    try:
        if not isinstance(data, dict):
            raise ValueError("expected a JSON object")
        parsed = _TaskFile.model_validate(data)
        tasks = parsed.tasks()
    except ValidationError as exc:
        raise TaskFileError(f"task file {path}: {first_error(exc)}") from None
    except ValueError as exc:
        raise TaskFileError(f"task file {path}: {exc}") from None
    return _task_set(tasks, parsed.splits or {}, path)


def _task_set(tasks: list[PoolTask], named: dict[str, list[str]], path: str | Path) -> PoolTasks:
    """The splits: `test` and `all` list every task in the file's order; the file's own splits replace or join them.
    A game's recorded solution is its one solving play."""
    by_id = {t.task_id: t for t in tasks}
    if len(by_id) != len(tasks):
        raise TaskFileError(f"task file {path}: two tasks share an id")
    ids = list(by_id)
    splits = {"test": ids, "all": ids, **named}
    for name, members in splits.items():
        unknown = next((m for m in members if m not in by_id), None)
        if unknown is not None:
            raise TaskFileError(f"task file {path}: split {name!r} names {unknown!r}, which is not a task in the file")
    plays = {t.task_id: [tuple(t.solution)] for t in tasks if t.solution}
    try:
        index = TaskIndex("pooltool", splits, plays)
    except ValueError as exc:
        raise TaskFileError(f"task file {path}: {exc}") from None
    return PoolTasks(by_id, index)


@lru_cache(maxsize=1)
def default_tasks() -> PoolTasks:
    """The project's 200 seeded games and their recorded solutions (`python -m icprl_envs_pool.build_tasks`)."""
    with resources.as_file(resources.files("icprl_envs_pool").joinpath(GAMES_FILE)) as path:
        return read_task_file(path)
