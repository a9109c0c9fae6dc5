"""Text <-> shot for the pool env: DeepPHY's `Speed: ..., Strikespot: ... Spin` options (aimed automatically at the
lowest-numbered ball) and, for non-VLM agents, the explicit JSON form `{"phi": deg, "V0": m/s, "a": side, "b": top}`
in pooltool's conventions (a > 0 strikes the left of the ball, b > 0 its top; fractions of the radius)."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from functools import cached_property

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from icprl_core.answers import json_object
from icprl_core.models import Action, HistoryEntry
from icprl_core.protocols import InvalidAction
from icprl_core.validation import first_error

from icprl_envs_pool.physics import default_physics
from icprl_envs_pool.prompts import fill

SPEEDS = ("Low", "Medium", "High")
ROWS = ("Top", "Middle", "Bottom")
COLUMNS = ("Left", "Center", "Right")
STRIKE_TABLES = ("deepphy", "half_radius")  # DeepPHY's 0.35/0.5 tip offsets, or the reference's +-0.5 everywhere
MAX_V0 = 10.0  # m/s of the cue stick; DeepPHY's High is 8

_SPEED_RE = re.compile(r"speed\s*[:=]?\s*\**\s*(low|medium|high)\b", re.IGNORECASE)
_SPOT_RE = re.compile(
    r"strike\s*-?\s*spot\s*[:=]?\s*\**\s*(top|middle|bottom)[\s,_-]*(left|center|centre|right)\b", re.IGNORECASE
)


class PoolShot(Action):
    """One shot: cue-stick speed V0, tip offsets (a, b) and the aim phi (None: at the lowest-numbered ball's centre)."""

    V0: float = Field(gt=0.0, le=MAX_V0)
    a: float = Field(ge=-0.9, le=0.9)
    b: float = Field(ge=-0.9, le=0.9)
    phi: float | None = Field(default=None, ge=0.0, lt=360.0)

    @model_validator(mode="after")
    def _on_the_ball(self) -> PoolShot:
        if self.a * self.a + self.b * self.b > 0.81:
            raise ValueError("the tip offset (a, b) must lie within 0.9 of the ball's radius")
        return self


class _ExplicitShot(BaseModel):
    """The JSON form as it arrives (validated before it becomes a PoolShot)."""

    model_config = ConfigDict(extra="forbid")

    phi: float | None = None
    V0: float
    a: float = 0.0
    b: float = 0.0


class PoolCodec:
    """DeepPHY's 27 options (3 speeds x 9 strike spots) plus the explicit JSON form. `epsilon` is the curation
    diversity threshold in `distance` units (one speed step is 1/3, one spot step 1/2)."""

    epsilon = 0.3

    def __init__(self, strike_table: str = "deepphy") -> None:
        if strike_table not in STRIKE_TABLES:
            raise ValueError(f"strike_table must be one of {STRIKE_TABLES}, not {strike_table!r}")
        self.strike_table = strike_table
        rows = default_physics().constants["options_deepphy" if strike_table == "deepphy" else "options_half_radius"]
        self._options = [PoolShot(V0=o["V0"], a=o["a"], b=o["b"]) for o in rows]
        self._labels = [(o["speed"], o["strikespot"]) for o in rows]

    @cached_property
    def instructions(self) -> str:
        return fill("action_format")

    # ---- the discretized space ------------------------------------------------------------------------------
    def actions(self) -> list[PoolShot]:
        """The 27 options in DeepPHY's order: 9 * speed + 3 * row + column."""
        return list(self._options)

    def option_index(self, action: PoolShot) -> int | None:
        """Which of the 27 options this shot is (None for an explicit shot)."""
        if action.phi is not None:
            return None
        for i, o in enumerate(self._options):
            if math.isclose(o.V0, action.V0) and math.isclose(o.a, action.a) and math.isclose(o.b, action.b):
                return i
        return None

    def option(self, speed: str, row: str, column: str) -> PoolShot:
        return self._options[9 * SPEEDS.index(speed) + 3 * ROWS.index(row) + COLUMNS.index(column)]

    # ---- text ---------------------------------------------------------------------------------------------
    def parse(self, text: str) -> PoolShot:
        if not isinstance(text, str):
            raise InvalidAction(f"expected text, got {type(text).__name__}")
        stripped = text.strip()
        if stripped.startswith("{"):
            return self._parse_json(stripped)
        speed = _SPEED_RE.search(text)
        spot = _SPOT_RE.search(text)
        missing = [name for name, m in (("Speed: Low|Medium|High", speed), ("Strikespot: <Top|Middle|Bottom> "
                   "<Left|Center|Right> Spin", spot)) if m is None]
        if missing:
            raise InvalidAction(f"could not find {' and '.join(missing)} in the answer")
        column = spot.group(2).capitalize().replace("Centre", "Center")
        return self.option(speed.group(1).capitalize(), spot.group(1).capitalize(), column)

    def _parse_json(self, text: str) -> PoolShot:
        raw = json_object(text, 'like {"phi": degrees, "V0": m/s, "a": side, "b": top}')
        try:
            shot = _ExplicitShot.model_validate(raw)
            return PoolShot(V0=shot.V0, a=shot.a, b=shot.b, phi=None if shot.phi is None else shot.phi % 360.0)
        except ValidationError as exc:
            raise InvalidAction(f"invalid shot: {first_error(exc)}") from None

    def format(self, action: PoolShot) -> str:
        i = self.option_index(action)
        if i is None:
            return json.dumps({"phi": action.phi, "V0": action.V0, "a": action.a, "b": action.b})
        speed, spot = self._labels[i]
        return f"Speed: {speed}, Strikespot: {spot} Spin"

    # ---- sampling and geometry ----------------------------------------------------------------------------
    def sample(self, rng: np.random.Generator) -> PoolShot:
        return self._options[int(rng.integers(len(self._options)))]

    def _grid(self, action: PoolShot) -> tuple[int, int, int]:
        i = self.option_index(action)
        if i is None:  # an explicit shot: the nearest option's cell
            aimless = action.model_copy(update={"phi": None})
            i = min(range(len(self._options)), key=lambda k: self.distance(self._options[k], aimless))
        return i // 9, (i // 3) % 3, i % 3

    def neighbors(self, action: PoolShot, j: int, rng: np.random.Generator) -> list[PoolShot]:
        """The options one step away in speed, row or column (up to 6), in a seeded random order."""
        s, r, c = self._grid(action)
        cells = [(s + ds, r + dr, c + dc) for ds, dr, dc in
                 ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1))]
        found = [self._options[9 * a + 3 * b + d] for a, b, d in cells if 0 <= a < 3 and 0 <= b < 3 and 0 <= d < 3]
        order = rng.permutation(len(found))
        return [found[k] for k in order[: max(0, j)]]

    def distance(self, a: PoolShot, b: PoolShot) -> float:
        """|dV0| / 9 + |da| + |db| (+ the aim difference / 180 degrees when both are explicit)."""
        d = abs(a.V0 - b.V0) / 9.0 + abs(a.a - b.a) + abs(a.b - b.b)
        if a.phi is not None and b.phi is not None:
            diff = abs(a.phi - b.phi) % 360.0
            d += min(diff, 360.0 - diff) / 180.0
        elif (a.phi is None) != (b.phi is None):
            d += 0.5
        return d

    def mock(self, rng: np.random.Generator, history: Sequence[HistoryEntry]) -> str:
        """DeepPHY's MOCK: a uniform option among those not yet tried in this game (any, once all were)."""
        tried = set()
        for entry in history:
            try:
                i = self.option_index(self.parse(entry.action_text))
            except InvalidAction:
                continue
            if i is not None:
                tried.add(i)
        untried = [i for i in range(len(self._options)) if i not in tried] or list(range(len(self._options)))
        return self.format(self._options[untried[int(rng.integers(len(untried)))]])
