"""Task sets: the project's own 40 games (package data), a game file in the reference schema, or the official games
of the `iphyre` package when it is installed. Each set has named splits in a fixed order that interleaves the groups;
`GameSet.task_index` makes it the env's `TaskIndex`, with the recorded solving plans at the env's frame rate as plays.

Game files are untrusted input: read with `icprl_core.tasks.read_json_file`, validated with pydantic, and any error is
one `TaskFileError` line naming the file."""

from __future__ import annotations

from functools import cache, cached_property
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, model_validator

from icprl_core.tasks import TaskFileError, TaskIndex, read_json_file
from icprl_core.validation import one_line
from icprl_envs_phyre.iphyre.codec import IPhyreCodec
from icprl_envs_phyre.iphyre.game import Click, Game, GameParams

ENV_NAME = "iphyre"
OWN_GAMES = "games.json.gz"  # in this package's `data/`, written by `python -m icprl_envs_phyre.iphyre.build_tasks`
GROUPS = ("basic", "noisy", "compositional", "multi_ball")  # I-PHYRE's four groups of ten, in its order


class GameSet(BaseModel):
    """Games by name, and the splits a file names. A file without splits puts every game in `test`; `all` is every
    game."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    games: tuple[Game, ...] = Field(min_length=1)
    splits: dict[str, tuple[str, ...]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _splits_name_games(self) -> GameSet:
        names = [g.name for g in self.games]
        if len(set(names)) != len(names):
            raise ValueError("game names must be unique in a task set")
        for split, members in self.splits.items():
            unknown = set(members) - set(names)
            if unknown:
                raise ValueError(f"split {split!r} names unknown games: {sorted(unknown)}")
        return self

    @cached_property
    def _by_name(self) -> dict[str, Game]:
        return {g.name: g for g in self.games}

    def game(self, name: str) -> Game:
        return self._by_name[name]

    @cached_property
    def _indexes(self) -> dict[int, TaskIndex]:
        return {}

    def task_index(self, fps: int) -> TaskIndex:
        """The env's task set at `fps`: the splits, and each game's recorded solving plans at `fps` as one-text
        plays; made once per game set and frame rate, so that envs built alike share it."""
        if fps not in self._indexes:
            plays = {}
            for game in self.games:
                codec = IPhyreCodec(len(game.params.eliminable_blocks))
                plays[game.name] = [(codec.format(IPhyreCodec.plan(p)),) for p in game.solutions.get(str(fps), ())]
            self._indexes[fps] = TaskIndex(ENV_NAME, self.split_ids(), plays)
        return self._indexes[fps]

    def split_ids(self) -> dict[str, list[str]]:
        """Every split's games in its fixed order (round-robin over the groups, so the first N cover them evenly):
        the file's splits (or `test` when it names none), then `all`."""
        everything = [g.name for g in self.games]
        named = dict(self.splits) if self.splits else {"test": everything}
        named["all"] = everything
        return {split: interleave_groups([self.game(n) for n in members]) for split, members in named.items()}


def interleave_groups(games: list[Game]) -> list[str]:
    """Names in round-robin order over the groups (I-PHYRE's group order first), keeping the order inside a group."""
    by_group: dict[str, list[str]] = {}
    for game in games:
        by_group.setdefault(game.group, []).append(game.name)
    order = sorted(by_group, key=lambda g: (GROUPS.index(g) if g in GROUPS else len(GROUPS), g))
    queues = [by_group[g] for g in order]
    names: list[str] = []
    for k in range(max(map(len, queues), default=0)):
        names.extend(q[k] for q in queues if k < len(q))
    return names


class _ReferencePlan(BaseModel):
    model_config = ConfigDict(extra="ignore")

    actions: tuple[Click, ...]


class _ReferenceRun(BaseModel):
    model_config = ConfigDict(extra="ignore")

    solving: tuple[_ReferencePlan, ...] = ()


class _ReferenceGame(BaseModel):
    """A game of the reference schema (`iphyre-reference-v1`); its solving plans per fps become `solutions`."""

    model_config = ConfigDict(extra="ignore")

    name: str
    group: str = "basic"
    params: GameParams
    runs: dict[str, _ReferenceRun] = Field(default_factory=dict)

    def game(self) -> Game:
        solutions = {fps: tuple(plan.actions for plan in run.solving) for fps, run in self.runs.items()}
        return Game(name=self.name, group=self.group, concept=self.name, params=self.params, solutions=solutions)


class _ReferenceFile(BaseModel):
    model_config = ConfigDict(extra="ignore")

    games: tuple[_ReferenceGame, ...]


_PARAS = TypeAdapter(dict[str, GameParams])


def parse_task_file(data: Any) -> GameSet:
    """A task set from decoded JSON: the reference schema, this package's own schema, or a `PARAS`-like mapping of
    game name to params."""
    if isinstance(data, dict) and str(data.get("schema", "")).startswith("iphyre-reference"):
        return GameSet(games=tuple(g.game() for g in _ReferenceFile.model_validate(data).games))
    if isinstance(data, dict) and "games" in data:
        return GameSet.model_validate(data)
    if isinstance(data, dict) and data:
        return GameSet(games=tuple(Game(name=k, concept=k, params=v) for k, v in _PARAS.validate_python(data).items()))
    raise ValueError("not an I-PHYRE task file: expected the reference schema, {'games': [...]} or {name: params}")


def load_task_file(path: str | Path) -> GameSet:
    """A task set from a JSON file (plain or gzip), or TaskFileError in one line naming the file."""
    data = read_json_file(path)
    try:
        return parse_task_file(data)
    except ValueError as exc:
        raise TaskFileError(f"task file {path}: {one_line(exc)}") from None


@cache
def load_own() -> GameSet:
    """The project's own 40 games with their recorded solutions and train/test split (read once per process)."""
    with resources.as_file(resources.files(__package__).joinpath("data", OWN_GAMES)) as path:
        return load_task_file(path)


def load_iphyre_package() -> GameSet:
    """The official 40 games from the installed `iphyre` package (its GAMES order, groups in blocks of ten)."""
    try:
        from iphyre.games import GAMES, PARAS  # an optional dependency, read as data only
    except ImportError as exc:
        raise RuntimeError("task_set='iphyre' needs the iphyre package (pip install iphyre)") from exc
    games = [
        Game(name=n, group=GROUPS[min(k // 10, len(GROUPS) - 1)], concept=n, params=GameParams.model_validate(PARAS[n]))
        for k, n in enumerate(GAMES)
    ]
    return GameSet(games=tuple(games))
