"""Text <-> timed plan for I-PHYRE: DeepPHY's `[{"time": t, "index": i}, ...]`, parsed as JSON, never evaluated.

Unlike DeepPHY, which clamped an out-of-range index silently, every malformed plan is an `InvalidAction` that says
what was wrong. Times are kept to 0.01 s, finer than a 60 fps frame, so that equal plans have equal text.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Sequence
from functools import cache

import numpy as np

from icprl_core.models import Action, HistoryEntry
from icprl_core.protocols import InvalidAction
from icprl_core.validation import TooDeep, untrusted_json
from icprl_envs_phyre.iphyre.game import Click
from icprl_envs_phyre.iphyre.physics import MAX_TIME
from icprl_envs_phyre.iphyre.prompts import fill

TIME_DECIMALS = 2
SAMPLE_GRID = 0.1  # s: the discretized time axis of `sample` (one frame at DeepPHY's 10 fps)
JITTERS = (0.0, -0.5, 0.5, -1.0, 1.0)  # s: the perturbation set B_delta shifts each event by one of these
MOCK_TIME_RANGE = (0.1, 15.0)  # s: DeepPHY's MOCK draws each click time from U(0.1, 15)
MAX_TEXT = 8192
_FENCE = re.compile(r"```(?:json)?\s*(.*?)```", re.DOTALL | re.IGNORECASE)
_LINE_COMMENT = re.compile(r"//[^\n]*")


MAX_ENUMERATED_CLICKS = 7  # up to 5^7 shifts are enumerated (vectorized); longer plans draw theirs
SAMPLED_SHIFT_TRIES = 50  # draws per wanted neighbour for longer plans


@cache
def _jitter_grid(n: int) -> np.ndarray:
    """Every combination of per-click shifts, in itertools.product order."""
    return np.array(list(itertools.product(JITTERS, repeat=n)))


def _valid_shifts(times: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The shifted time vectors that move something, stay inside 0-15 s and keep the click order."""
    new = np.round(times + grid, TIME_DECIMALS)
    ok = grid.any(axis=1) & (new >= 0.0).all(axis=1) & (new <= MAX_TIME).all(axis=1)
    ok &= (np.diff(new, axis=1) >= 0).all(axis=1)
    return new[ok]


class IPhyrePlan(Action):
    """A whole attempt: the clicks sorted by time, each block at most once. The empty plan does nothing."""

    clicks: tuple[Click, ...] = ()


def _reject_constant(name: str) -> float:
    raise InvalidAction(f"{name} is not a number; times must be finite numbers of seconds")


class IPhyreCodec:
    """The action codec of one game: `n_blocks` eliminable blocks, indices 0..n_blocks-1."""

    epsilon = 0.1  # d_A below which two plans count as the same for curation

    def __init__(self, n_blocks: int) -> None:
        if n_blocks < 1:
            raise ValueError("a game needs at least one eliminable block")
        self.n_blocks = n_blocks
        self.instructions = fill("action_format", n_blocks=n_blocks, max_index=n_blocks - 1, max_time=f"{MAX_TIME:g}")

    # ---- text <-> plan --------------------------------------------------------------------------------------------
    def parse(self, text: str) -> IPhyrePlan:
        if not isinstance(text, str):
            raise InvalidAction("the plan must be text")
        if len(text) > MAX_TEXT:
            raise InvalidAction(f"the answer is longer than {MAX_TEXT} characters")
        fenced = _FENCE.search(text)
        body = _LINE_COMMENT.sub("", fenced.group(1) if fenced else text).strip()
        data = self._load_json(body)
        if not isinstance(data, list):
            raise InvalidAction('the plan must be a JSON list like [{"time": 1.5, "index": 0}]')
        clicks, seen = [], set()
        for k, item in enumerate(data):
            click = self._click(k, item)
            if click.index in seen:
                raise InvalidAction(f"block {click.index} is clicked twice; each block can be eliminated only once")
            seen.add(click.index)
            clicks.append(click)
        return self.plan(clicks)

    def _load_json(self, body: str):
        """The decoded plan: the whole body, else its outermost [...]. Model output may hold anything `json.loads`
        refuses, including an integer too long to convert and nesting too deep to decode: each is an InvalidAction."""
        candidates = [body]
        start, end = body.find("["), body.rfind("]")
        if 0 <= start < end:
            candidates.append(body[start : end + 1])
        for text in candidates:
            try:
                return untrusted_json(text, parse_constant=_reject_constant)
            except InvalidAction:
                raise
            except TooDeep:
                raise InvalidAction("the plan is nested too deeply to be a list of events") from None
            except ValueError as exc:
                if not isinstance(exc, json.JSONDecodeError):
                    raise InvalidAction(f"the plan holds a value JSON cannot decode: {str(exc)[:80]}") from None
        raise InvalidAction('no JSON plan found; answer with a list like [{"time": 1.5, "index": 0}]')

    def _click(self, k: int, item) -> Click:
        if not isinstance(item, dict) or set(item) != {"time", "index"}:
            raise InvalidAction(f'event {k} must be an object with exactly the keys "time" and "index"')
        time, index = item["time"], item["index"]
        if isinstance(time, bool) or not isinstance(time, (int, float)) or not math.isfinite(time):
            raise InvalidAction(f"event {k}: time must be a number of seconds, got {time!r}")
        if not 0.0 <= time <= MAX_TIME:
            raise InvalidAction(f"event {k}: time {time} s is outside 0-{MAX_TIME:g} s")
        if isinstance(index, bool) or not isinstance(index, int):
            raise InvalidAction(f"event {k}: index must be an integer block id, got {index!r}")
        if not 0 <= index < self.n_blocks:
            raise InvalidAction(
                f"event {k}: index {index} is out of range; this game's eliminable blocks are 0-{self.n_blocks - 1}"
            )
        return Click(time=round(float(time), TIME_DECIMALS), index=index)

    @staticmethod
    def plan(clicks: Sequence[Click]) -> IPhyrePlan:
        """The canonical plan of some clicks: times to 0.01 s, sorted by time (stable)."""
        rounded = [Click(time=round(c.time, TIME_DECIMALS), index=c.index) for c in clicks]
        return IPhyrePlan(clicks=tuple(sorted(rounded, key=lambda c: c.time)))

    def format(self, action: Action) -> str:
        plan = self._check(action)
        return json.dumps([{"time": c.time, "index": c.index} for c in plan.clicks])

    def _check(self, action: Action) -> IPhyrePlan:
        if not isinstance(action, IPhyrePlan):
            raise TypeError(f"not an I-PHYRE plan: {type(action).__name__}")
        return action

    # ---- the action space -----------------------------------------------------------------------------------------
    def sample(self, rng: np.random.Generator) -> IPhyrePlan:
        """Uniform over the discretized space: each block independently unclicked or clicked in the middle of one of
        the 0.1 s grid's frames (0.05, 0.15, ..., 14.95 s), where the solver's recorded plans click at 10 fps: curated
        failures and solutions share one time grid, so that the digits of a time do not tell its label."""
        slots = round(MAX_TIME / SAMPLE_GRID)
        choice = rng.integers(0, slots + 1, size=self.n_blocks)  # 0 = not clicked, s = in the s-th frame
        return self.plan([Click(time=(s - 0.5) * SAMPLE_GRID, index=i) for i, s in enumerate(choice) if s > 0])

    def neighbors(self, action: Action, j: int, rng: np.random.Generator) -> list[IPhyrePlan]:
        """B_delta(a): a subset of the clicks shifted by +-0.5 s or +-1.0 s each, inside 0-15 s, click order kept."""
        plan = self._check(action)
        times = np.array([c.time for c in plan.clicks])
        if not len(times):
            return []
        if len(times) <= MAX_ENUMERATED_CLICKS:
            shifted = _valid_shifts(times, _jitter_grid(len(times)))
            if len(shifted) > j:
                shifted = shifted[np.sort(rng.choice(len(shifted), size=j, replace=False))]
        else:  # 5^n shifts: draw them instead; the set is far larger than any j
            found: dict[tuple[float, ...], None] = {}
            for _ in range(SAMPLED_SHIFT_TRIES * j):
                if len(found) >= j:
                    break
                for new in _valid_shifts(times, rng.choice(JITTERS, size=(1, len(times)))):
                    found[tuple(new)] = None
            shifted = np.array(list(found))
        return [
            IPhyrePlan(clicks=tuple(Click(time=float(t), index=c.index) for t, c in zip(new, plan.clicks)))
            for new in shifted
        ]

    def distance(self, a: Action, b: Action) -> float:
        """Mean over the blocks either plan clicks: |dt| / 15 s where both click it, 1 where only one does."""
        ta = {c.index: c.time for c in self._check(a).clicks}
        tb = {c.index: c.time for c in self._check(b).clicks}
        blocks = ta.keys() | tb.keys()
        if not blocks:
            return 0.0
        cost = [min(abs(ta[i] - tb[i]), MAX_TIME) / MAX_TIME if i in ta and i in tb else 1.0 for i in blocks]
        return float(sum(cost) / len(blocks))

    def mock(self, rng: np.random.Generator, history: Sequence[HistoryEntry]) -> str:
        """DeepPHY's MOCK: ceil(0.9 N) to N distinct blocks, each at a time ~ U(0.1, 15) s rounded to 0.01."""
        low = math.ceil(0.9 * self.n_blocks)
        count = int(rng.integers(low, self.n_blocks + 1))
        blocks = rng.choice(self.n_blocks, size=count, replace=False)
        times = rng.uniform(*MOCK_TIME_RANGE, size=count)
        return self.format(self.plan([Click(time=float(t), index=int(i)) for i, t in zip(blocks, times)]))
