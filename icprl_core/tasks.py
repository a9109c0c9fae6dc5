"""The task half of the env contract: a task set's splits, its recorded solutions, and the errors a user sees.

Every env holds a `TaskSet` (`PhysicsEnv.tasks`): `splits` in a fixed order, `ids(split)` in the split's fixed order,
`solutions(task_id)` (recorded solving plays, possibly none) and `task_id in tasks`. `TaskIndex` is the ready one that
the six envs use; a plugin may bring its own object with the same four members (`protocols.TaskSet`).

A *solving play* is the action texts that solve a task from its reset, one per step, in order: one text for a
one-step env (PHYRE), one per decision of the attempt for a multi-step env (Kinetix, Angry Birds, Cut the Rope), one
per shot for an env whose state carries over between attempts (Pooltool).

Task files are untrusted input: `read_json_file` reads one (plain or gzip) with a size limit, refusing NaN and nesting deep enough to crash the parser, and says
in one line what was wrong, naming the file.
"""

from __future__ import annotations

import gzip
import json
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from icprl_core.validation import TooDeep, untrusted_json

MAX_TASK_FILE_BYTES = 256 * 1024 * 1024

Play = tuple[str, ...]
Value = TypeVar("Value")


class UnknownSplit(KeyError):
    """A split the env does not have. One line naming the env and the splits it has (`str` is not KeyError's repr)."""

    def __init__(self, env: str, split: str, splits: Iterable[str]) -> None:
        self.env, self.split, self.splits = env, split, tuple(splits)
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.env} has no split {self.split!r}; its splits: {', '.join(self.splits) or '(none)'}"


class UnknownTask(KeyError):
    """A task id the env's task set does not hold; names the env, the id and where valid ids are listed."""

    def __init__(self, env: str, task_id: str, example: str | None = None) -> None:
        self.env, self.task_id, self.example = env, task_id, example
        super().__init__(str(self))

    @classmethod
    def of(cls, env: str, task_id: str, tasks: Any) -> UnknownTask:
        """The error for a task set (any `TaskSet`), with an id of its test split, or of its first, as the example."""
        splits = sorted(tasks.splits, key=lambda s: s != "test")
        example = next((ids[0] for split in splits if (ids := tasks.ids(split))), None)
        return cls(env, task_id, example)

    def __str__(self) -> str:
        hint = f" (its ids look like {self.example!r})" if self.example else ""
        return f"{self.env} has no task {self.task_id!r}{hint}"


class TaskFileError(ValueError):
    """A task file that cannot be read; the message names the file and what was wrong."""


@dataclass(frozen=True)
class TaskIndex:
    """Splits (id lists in their fixed order) and recorded solving plays of one task set."""

    env: str
    split_ids: Mapping[str, Sequence[str]]
    plays: Mapping[str, Sequence[Sequence[str]]] = field(default_factory=dict)
    _members: frozenset[str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        members: set[str] = set()
        for split, ids in self.split_ids.items():
            if len(set(ids)) != len(ids):
                raise ValueError(f"{self.env}: split {split!r} names a task twice")
            members.update(ids)
        object.__setattr__(self, "_members", frozenset(members))

    @property
    def splits(self) -> tuple[str, ...]:
        return tuple(self.split_ids)

    def ids(self, split: str) -> list[str]:
        if split not in self.split_ids:
            raise UnknownSplit(self.env, split, self.split_ids)
        return list(self.split_ids[split])

    def solutions(self, task_id: str) -> list[Play]:
        self.check(task_id)
        return [tuple(play) for play in self.plays.get(task_id, ())]

    def check(self, task_id: str) -> None:
        """UnknownTask unless the set holds the id."""
        if task_id not in self._members:
            raise UnknownTask.of(self.env, task_id, self)

    def __contains__(self, task_id: object) -> bool:
        return task_id in self._members


class Lazily(Mapping[str, Value]):
    """A mapping over known keys whose values are made when first asked for, then kept: a packaged task set is read
    once per process as an index, and only the tasks a run plays are validated (and their plays worked out)."""

    def __init__(self, keys: Iterable[str], make: Callable[[str], Value]) -> None:
        self._keys = dict.fromkeys(keys)
        self._make = make
        self._made: dict[str, Value] = {}

    def __getitem__(self, key: str) -> Value:
        if key not in self._made:
            if key not in self._keys:
                raise KeyError(key)
            self._made[key] = self._make(key)
        return self._made[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def __contains__(self, key: object) -> bool:
        return key in self._keys


def read_json_file(path: str | Path, what: str = "task file") -> Any:
    """The decoded JSON of a file (gzip when it starts with gzip's magic), or TaskFileError in one line."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_TASK_FILE_BYTES:
            raise TaskFileError(f"{what} {path}: {size} bytes, more than the {MAX_TASK_FILE_BYTES} allowed")
        raw = path.read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
    except FileNotFoundError:
        raise TaskFileError(f"{what} {path} does not exist") from None
    except (OSError, EOFError) as exc:
        raise TaskFileError(f"{what} {path}: cannot be read ({exc})") from None
    try:
        return untrusted_json(raw, parse_constant=_no_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TaskFileError(f"{what} {path}: not valid JSON ({exc})") from None
    except TooDeep:
        raise TaskFileError(f"{what} {path}: JSON nested too deeply to be a task file") from None
    except ValueError as exc:
        raise TaskFileError(f"{what} {path}: {exc}") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")
