"""Text ↔ PHYRE ball action: DeepPHY's `Cell: N, Radius: R` and PHYRE's continuous (x, y, r) for non-VLM agents.

Cells are the 8×8 grid of the annotated image, numbered 1–64 row-major from the top left; radii 1–8. DeepPHY's
conversion (SPEC §6): cell N → the centre of that cell in PHYRE's normalized coordinates with y flipped (cell 1 →
(0.0625, 0.9375)); radius R → r = 0.0625 + (R − 1)/7 · 0.9375, linear from 0.0625 to 1. Model text is untrusted:
it is matched against a small grammar and validated, never evaluated.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Sequence

import numpy as np
from pydantic import Field, ValidationError

from icprl_core.models import Action, HistoryEntry
from icprl_core.protocols import InvalidAction
from icprl_core.validation import untrusted_json

GRID = 8
CELLS = GRID * GRID
RADII = 8
R_MIN, R_SPAN = 0.0625, 0.9375
CELL_WIDTH = 1.0 / GRID
EPSILON = CELL_WIDTH  # default curation diversity threshold: one grid cell in normalized units

_FENCE = re.compile(r"```[a-zA-Z]*")
_CELL = re.compile(r"\bcell\b\s*(?:number|no\.?|#)?\s*[:=]?\s*(-?\d+(?:\.\d+)?)", re.IGNORECASE)
_RADIUS = re.compile(r"\bradius\b\s*(?:size|level)?\s*[:=]?\s*(-?\d+(?:\.\d+)?)", re.IGNORECASE)
_JSON_OBJECT = re.compile(r"\{[^{}]*\}")


class CellAction(Action):
    """DeepPHY's discretized action: a grid cell and a radius level."""

    cell: int = Field(ge=1, le=CELLS)
    radius: int = Field(ge=1, le=RADII)

    def normalized(self) -> tuple[float, float, float]:
        row, col = divmod(self.cell - 1, GRID)
        return ((col + 0.5) / GRID, 1.0 - (row + 0.5) / GRID, R_MIN + (self.radius - 1) / (RADII - 1) * R_SPAN)


class BallAction(Action):
    """PHYRE's continuous ball action, normalized to [0, 1]: x = a0·255, y = a1·255, radius = 2 + a2·30 px."""

    x: float = Field(ge=0.0, le=1.0)
    y: float = Field(ge=0.0, le=1.0)
    r: float = Field(ge=0.0, le=1.0)

    def normalized(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.r)


PhyreAction = CellAction | BallAction


class PhyreCodec:
    """The `phyre` ActionCodec."""

    epsilon = EPSILON

    def __init__(self, instructions: str = "") -> None:
        self.instructions = instructions

    def parse(self, text: str) -> PhyreAction:
        if not isinstance(text, str):
            raise InvalidAction(f"expected text, got {type(text).__name__}")
        body = _FENCE.sub(" ", text)
        for match in reversed(_JSON_OBJECT.findall(body)):
            parsed = _from_json(match)
            if parsed is not None:
                return parsed
        cells, radii = _CELL.findall(body), _RADIUS.findall(body)
        if not cells and not radii:
            raise InvalidAction("no action found: answer with 'Cell: N, Radius: R' (N 1-64, R 1-8)")
        if not cells:
            raise InvalidAction("no cell given: answer with 'Cell: N, Radius: R' (N 1-64)")
        if not radii:
            raise InvalidAction("no radius given: answer with 'Cell: N, Radius: R' (R 1-8)")
        cell, radius = _integer("cell", cells[-1]), _integer("radius", radii[-1])
        if not 1 <= cell <= CELLS:
            raise InvalidAction(f"cell {cell} is out of range: cells are numbered 1-{CELLS}")
        if not 1 <= radius <= RADII:
            raise InvalidAction(f"radius {radius} is out of range: radii are 1-{RADII}")
        return CellAction(cell=cell, radius=radius)

    def format(self, action: Action) -> str:
        if isinstance(action, CellAction):
            return f"Cell: {action.cell}, Radius: {action.radius}"
        if isinstance(action, BallAction):
            return json.dumps({"x": round(action.x, 6), "y": round(action.y, 6), "r": round(action.r, 6)})
        raise TypeError(f"not a phyre action: {type(action).__name__}")

    def sample(self, rng: np.random.Generator) -> CellAction:
        return CellAction(cell=int(rng.integers(1, CELLS + 1)), radius=int(rng.integers(1, RADII + 1)))

    def actions(self) -> list[CellAction]:
        """All 512 discretized actions, cell-major."""
        return [CellAction(cell=c, radius=r) for c, r in itertools.product(range(1, CELLS + 1), range(1, RADII + 1))]

    def neighbors(self, action: Action, j: int, rng: np.random.Generator) -> list[PhyreAction]:
        """B_δ(a): the cell moved one step in 4 directions × radius −1, 0, +1 (12, fewer at the grid's edges)."""
        if isinstance(action, CellAction):
            row, col = divmod(action.cell - 1, GRID)
            found = [
                CellAction(cell=(row + dr) * GRID + col + dc + 1, radius=action.radius + dradius)
                for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))
                for dradius in (-1, 0, 1)
                if 0 <= row + dr < GRID and 0 <= col + dc < GRID and 1 <= action.radius + dradius <= RADII
            ]
        elif isinstance(action, BallAction):
            step_r = R_SPAN / (RADII - 1)
            found = []
            for (dx, dy), dr in itertools.product(((0, 1), (0, -1), (-1, 0), (1, 0)), (-1, 0, 1)):
                x, y, r = action.x + dx * CELL_WIDTH, action.y + dy * CELL_WIDTH, action.r + dr * step_r
                if 0.0 <= x <= 1.0 and 0.0 <= y <= 1.0 and 0.0 <= r <= 1.0:
                    found.append(BallAction(x=x, y=y, r=r))
        else:
            raise TypeError(f"not a phyre action: {type(action).__name__}")
        if j >= len(found):
            return found
        return [found[i] for i in sorted(rng.choice(len(found), size=max(j, 0), replace=False))]

    def distance(self, a: Action, b: Action) -> float:
        """Euclidean distance of the two balls in PHYRE's normalized (x, y, r)."""
        return math.dist(_normalized(a), _normalized(b))

    def mock(self, rng: np.random.Generator, history: Sequence[HistoryEntry]) -> str:
        """DeepPHY's MOCK answer: a uniform cell and radius (its 10% unparseable share is the mock policy's)."""
        return self.format(self.sample(rng))


def _normalized(action: Action) -> tuple[float, float, float]:
    if not isinstance(action, (CellAction, BallAction)):
        raise TypeError(f"not a phyre action: {type(action).__name__}")
    return action.normalized()


def _integer(name: str, token: str) -> int:
    value = float(token)
    if not value.is_integer():
        raise InvalidAction(f"{name} must be a whole number, got {token}")
    return int(value)


def _from_json(snippet: str) -> PhyreAction | None:
    """The action of a JSON object {"x", "y", "r"} or {"cell", "radius"}; None when it is not one of those."""
    try:
        data = untrusted_json(snippet)
    except ValueError:  # not JSON, too deep, or an integer past Python's digit limit
        return None
    if not isinstance(data, dict):
        return None
    keys = {k.lower() for k in data}
    data = {k.lower(): v for k, v in data.items()}
    try:
        if keys == {"x", "y", "r"}:
            return BallAction.model_validate(data, strict=False)
        if keys == {"cell", "radius"}:
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in data.values()):
                raise InvalidAction("cell and radius must be whole numbers")
            return CellAction.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
        raise InvalidAction(f"invalid action {snippet}: {problems}") from None
    if keys & {"x", "y", "r", "cell", "radius"}:
        raise InvalidAction(f"a JSON action has keys x, y, r (or cell, radius), got {sorted(keys)}")
    return None
