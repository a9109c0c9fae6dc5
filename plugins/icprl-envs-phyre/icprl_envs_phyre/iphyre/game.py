"""The I-PHYRE game description (the original's `PARAS` schema), validated, because level files are untrusted input."""

from __future__ import annotations

import math
from functools import cached_property

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Point = tuple[float, float]
Segment = tuple[Point, Point]
BallSpec = tuple[float, float, float]


def _finite(values: list[float], what: str) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} must be finite numbers")


class Click(BaseModel):
    """One timed elimination: at `time` seconds, click the centre of eliminable block number `index`."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    time: float = Field(allow_inf_nan=False)
    index: int = Field(ge=0, strict=True)


class GameParams(BaseModel):
    """One game exactly as `iphyre.games.PARAS[name]` writes it: blocks first, then balls, in every per-object list."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    block: tuple[Segment, ...] = Field(min_length=1)
    ball: tuple[BallSpec, ...] = Field(min_length=1)
    eli: tuple[int, ...]
    dynamic: tuple[int, ...]
    joint: tuple[tuple[int, int], ...] = ()
    spring: tuple[tuple[int, int], ...] = ()

    @field_validator("eli", "dynamic")
    @classmethod
    def _flags(cls, flags: tuple[int, ...]) -> tuple[int, ...]:
        if any(f not in (0, 1) for f in flags):
            raise ValueError("eli and dynamic flags must be 0 or 1")
        return flags

    @model_validator(mode="after")
    def _consistent(self) -> GameParams:
        n = len(self.block) + len(self.ball)
        if len(self.eli) != n or len(self.dynamic) != n:
            got = f"{len(self.eli)} and {len(self.dynamic)}"
            raise ValueError(f"eli and dynamic need one flag per block then per ball ({n}), got {got}")
        for (a, b) in self.block:
            _finite([*a, *b], "block end points")
            if a == b:
                raise ValueError("a block needs two distinct end points")
        for x, y, r in self.ball:
            _finite([x, y, r], "ball x, y, radius")
            if r <= 0:
                raise ValueError("ball radius must be positive")
        nb = len(self.block)
        if any(self.eli[nb:]) or not all(self.dynamic[nb:]):
            raise ValueError("balls are always dynamic and never eliminable")
        if any(self.eli[i] and self.dynamic[i] for i in range(nb)):
            raise ValueError("an eliminable block must be static (clicks land on its fixed centre)")
        for kind, pairs in (("joint", self.joint), ("spring", self.spring)):
            for i, j in pairs:
                if not (0 <= i < n and 0 <= j < n) or i == j:
                    raise ValueError(f"{kind} {[i, j]} must join two different objects among {n}")
        return self

    @cached_property
    def eliminable_blocks(self) -> tuple[int, ...]:
        """Block numbers of the eliminable blocks: action index i clicks block `eliminable_blocks[i]`."""
        return tuple(i for i in range(len(self.block)) if self.eli[i])

    def centre(self, block: int) -> Point:
        """The midpoint of a block's end points, where its body sits and where a click on it lands."""
        (x1, y1), (x2, y2) = self.block[block]
        return ((x1 + x2) / 2, (y1 + y2) / 2)


class Game(BaseModel):
    """A named game of a task set, with the plans known to solve it per frame rate (`solutions["10"]`)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(min_length=1, max_length=80, pattern=r"^[A-Za-z0-9_.\-]+$")
    group: str = "basic"
    concept: str = ""
    params: GameParams
    solutions: dict[str, tuple[tuple[Click, ...], ...]] = Field(default_factory=dict)
    mock_success_rate: float | None = Field(default=None, ge=0.0, le=1.0)  # share of MOCK plans that solve it, 10 fps
