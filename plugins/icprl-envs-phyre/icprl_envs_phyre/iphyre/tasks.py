"""Task sets: the project's own 40 games (package data), a game file in the reference schema, or the official games
of the `iphyre` package when it is installed. Each set has named splits in a fixed order that interleaves the groups."""

from __future__ import annotations

import gzip
import json
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from icprl_envs_phyre.iphyre.game import Click, Game, GameParams

OWN_GAMES = "games.json.gz"  # in this package's `data/`, written by `python -m icprl_envs_phyre.iphyre.build_tasks`
GROUPS = ("basic", "noisy", "compositional", "multi_ball")  # I-PHYRE's four groups of ten, in its order


class TaskSet(BaseModel):
    """Games by name, and splits naming them. A file without splits puts every game in `test` (and `all`)."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    name: str = "games"
    games: tuple[Game, ...] = Field(min_length=1)
    splits: dict[str, tuple[str, ...]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _splits_name_games(self) -> TaskSet:
        names = [g.name for g in self.games]
        if len(set(names)) != len(names):
            raise ValueError("game names must be unique in a task set")
        for split, members in self.splits.items():
            unknown = set(members) - set(names)
            if unknown:
                raise ValueError(f"split {split!r} names unknown games: {sorted(unknown)}")
        return self

    def game(self, name: str) -> Game:
        for game in self.games:
            if game.name == name:
                return game
        raise KeyError(f"no game {name!r} in task set {self.name!r}")

    def split(self, split: str) -> list[str]:
        """The games of a split in its fixed order: round-robin over the groups, so the first N cover them evenly."""
        if split == "all":
            members = [g.name for g in self.games]
        elif split in self.splits:
            members = list(self.splits[split])
        elif not self.splits and split == "test":
            members = [g.name for g in self.games]
        else:
            known = sorted({"all", *self.splits} | ({"test"} if not self.splits else set()))
            raise KeyError(f"task set {self.name!r} has no split {split!r}; it has {known}")
        return interleave_groups([self.game(n) for n in members])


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


def _reference_game(entry: dict[str, Any]) -> Game:
    """A game of the reference schema (`iphyre-reference-v1`): its solving plans per fps become `solutions`."""
    runs = entry.get("runs", {})
    solutions = {
        fps: tuple(tuple(Click.model_validate(a) for a in seq["actions"]) for seq in run.get("solving", []))
        for fps, run in runs.items()
    }
    return Game(name=entry["name"], group=entry.get("group", "basic"), concept=entry["name"], params=entry["params"],
                solutions=solutions)


def parse_task_file(data: Any, name: str) -> TaskSet:
    """A task set from decoded JSON: the reference schema, this package's own schema, or a `PARAS`-like mapping of
    game name to params."""
    if isinstance(data, dict) and data.get("schema", "").startswith("iphyre-reference"):
        if not isinstance(data.get("games"), list):
            raise ValueError("a reference file needs a list of games")
        return TaskSet(name=name, games=tuple(_reference_game(g) for g in data["games"]))
    if isinstance(data, dict) and "games" in data:
        return TaskSet.model_validate({"name": name, **data})
    if isinstance(data, dict) and data:
        games = [Game(name=k, concept=k, params=GameParams.model_validate(v)) for k, v in data.items()]
        return TaskSet(name=name, games=tuple(games))
    raise ValueError("not an I-PHYRE task file: expected the reference schema, {'games': [...]} or {name: params}")


def load_task_file(path: str | Path) -> TaskSet:
    """A task set from a JSON file (gzip if it ends in .gz)."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8") as f:
        data = json.load(f)
    return parse_task_file(data, path.stem)


def load_own() -> TaskSet:
    """The project's own 40 games with their recorded solutions and train/test split."""
    with resources.files(__package__).joinpath("data", OWN_GAMES).open("rb") as raw, gzip.open(raw, "rt") as f:
        return parse_task_file(json.load(f), "own")


def load_iphyre_package() -> TaskSet:
    """The official 40 games from the installed `iphyre` package (its GAMES order, groups in blocks of ten)."""
    try:
        from iphyre.games import GAMES, PARAS  # an optional dependency, read as data only
    except ImportError as exc:
        raise RuntimeError("task_set='iphyre' needs the iphyre package (pip install iphyre)") from exc
    games = [
        Game(name=n, group=GROUPS[min(k // 10, len(GROUPS) - 1)], concept=n, params=GameParams.model_validate(PARAS[n]))
        for k, n in enumerate(GAMES)
    ]
    return TaskSet(name="iphyre", games=tuple(games))
