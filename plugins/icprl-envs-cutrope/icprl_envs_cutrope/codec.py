"""Text ↔ action for Cut the Rope: DeepPHY's bracketed calls, parsed by a small grammar (never evaluated).

    [cut_pin(id=3)]  [cut_active_pin(id=1)]  [pop_bubble(id=2)]  [tap_air_cushion(id=1, times=2)]  [sleep(seconds=0.5)]

The JSON form is `{"name": "tap_air_cushion", "id": 1, "times": 2}` (or `{"name": "sleep", "seconds": 0.5}`).
The codec is bound to the live world through a `SceneView`, so that an unknown id or a used-up object is an invalid
action with a clear message, and so that the discretized space (`actions()`) and MOCK see what is still there.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import ValidationError, model_validator

from icprl_core.answers import json_object
from icprl_core.models import Action, HistoryEntry
from icprl_core.protocols import InvalidAction
from icprl_core.validation import first_error

from icprl_envs_cutrope.prompts import fill

ActionName = Literal["cut_pin", "cut_active_pin", "pop_bubble", "tap_air_cushion", "sleep"]
OBJECT_OF = {"cut_pin": "Pin", "cut_active_pin": "Active Pin", "pop_bubble": "Bubble", "tap_air_cushion": "Air Cushion"}
MAX_TAPS = 5
SLEEP_MIN, SLEEP_MAX = 0.1, 5.0  # seconds a sleep may last; parsed values are rounded to 0.1 s
SLEEP_CHOICES = (0.5, 1.0, 2.0)  # the sleeps of the discretized space
NEIGHBOR_SLEEP_STEP = 0.5
EPSILON = 0.5  # curation diversity threshold on `distance`

_CALL = re.compile(r"\[\s*([a-z_]+)\s*\(([^()\[\]]*)\)\s*\]")
_BARE_CALL = re.compile(r"^\s*([a-z_]+)\s*\(([^()\[\]]*)\)\s*$")
_ARGUMENT = re.compile(r"^\s*([a-z_]+)\s*=\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+))\s*$")


class CutRopeAction(Action):
    """One action: `name` with `id` (1-based, per object kind), `times` (air cushions) or `seconds` (sleep)."""

    name: ActionName
    id: int | None = None
    times: int | None = None
    seconds: float | None = None

    @model_validator(mode="after")
    def _fields_fit_name(self) -> CutRopeAction:
        if self.name == "sleep":
            if self.seconds is None or self.id is not None or self.times is not None:
                raise ValueError("sleep takes exactly one argument, seconds")
            if not SLEEP_MIN <= self.seconds <= SLEEP_MAX:
                raise ValueError(f"sleep seconds must be between {SLEEP_MIN} and {SLEEP_MAX}, got {self.seconds}")
            object.__setattr__(self, "seconds", round(self.seconds, 1))
            return self
        if self.id is None or self.seconds is not None:
            raise ValueError(f"{self.name} takes an id" + (" and times" if self.name == "tap_air_cushion" else ""))
        if self.id < 1:
            raise ValueError(f"ids start at 1, got {self.id}")
        if self.name == "tap_air_cushion":
            if self.times is None:
                object.__setattr__(self, "times", 1)
            if not 1 <= self.times <= MAX_TAPS:
                raise ValueError(f"times must be between 1 and {MAX_TAPS}, got {self.times}")
        elif self.times is not None:
            raise ValueError(f"{self.name} takes only an id")
        return self


@dataclass(frozen=True)
class SceneView:
    """The ids (1-based) that an action may name right now; `reason` says why another id may not."""

    pins: tuple[int, ...] = ()
    active_pins: tuple[int, ...] = ()  # active pins holding a rope that can be cut
    bubbles: tuple[int, ...] = ()
    air_cushions: tuple[int, ...] = ()
    counts: tuple[int, int, int, int] = (0, 0, 0, 0)  # how many of each kind the level has
    unused_active_pins: tuple[int, ...] = ()  # active pins not cut yet (with a rope or not), for MOCK
    reasons: tuple[tuple[str, int, str], ...] = ()  # (action name, id, why it is used up)

    def allowed(self, name: str) -> tuple[int, ...]:
        return {"cut_pin": self.pins, "cut_active_pin": self.active_pins, "pop_bubble": self.bubbles,
                "tap_air_cushion": self.air_cushions}[name]

    def count(self, name: str) -> int:
        return self.counts[list(OBJECT_OF).index(name)]


class CutRopeCodec:
    """The ActionCodec of `cutrope`. `scene` returns the live SceneView (None: syntax is checked, ids are not)."""

    epsilon = EPSILON

    def __init__(self, scene: Callable[[], SceneView | None] | None = None) -> None:
        self._scene = scene or (lambda: None)
        self.instructions = fill("action_format")

    # ---- text ----------------------------------------------------------------------------------------------------
    def parse(self, text: str) -> CutRopeAction:
        action = self._parse_syntax(text)
        self._check_against_scene(action)
        return action

    def format(self, action: CutRopeAction) -> str:
        if action.name == "sleep":
            return f"[sleep(seconds={action.seconds:g})]"
        if action.name == "tap_air_cushion":
            return f"[tap_air_cushion(id={action.id}, times={action.times})]"
        return f"[{action.name}(id={action.id})]"

    def _parse_syntax(self, text: str) -> CutRopeAction:
        if not isinstance(text, str):
            raise InvalidAction(f"an action is text, not {type(text).__name__}")
        stripped = text.strip()
        if stripped.startswith("{"):
            return self._parse_json(stripped)
        calls = _CALL.findall(text)
        if not calls:
            bare = _BARE_CALL.match(text)
            if bare is None:
                raise InvalidAction(
                    "no action found: answer with one call in brackets, e.g. [cut_pin(id=1)] or [sleep(seconds=0.5)]"
                )
            calls = [bare.groups()]
        if len(calls) > 1:
            raise InvalidAction(f"one action per step, found {len(calls)}: {', '.join(n for n, _ in calls)}")
        name, argument_text = calls[0]
        if name not in (*OBJECT_OF, "sleep"):
            raise InvalidAction(f"unknown action {name!r}; use one of {', '.join((*OBJECT_OF, 'sleep'))}")
        arguments: dict[str, float | int] = {}
        for part in filter(str.strip, argument_text.split(",")):
            match = _ARGUMENT.match(part)
            if match is None:
                raise InvalidAction(f"bad argument {part.strip()!r} in {name}: write key=number")
            key, value = match.groups()
            if key in arguments:
                raise InvalidAction(f"argument {key!r} given twice in {name}")
            if key not in ("id", "times", "seconds"):
                raise InvalidAction(f"unknown argument {key!r} in {name}")
            arguments[key] = float(value) if key == "seconds" else _integer(key, value)
        return self._validate({"name": name, **arguments})

    def _parse_json(self, text: str) -> CutRopeAction:
        return self._validate(json_object(text, "with a 'name'"))

    @staticmethod
    def _validate(data: dict) -> CutRopeAction:
        try:
            return CutRopeAction.model_validate(data)
        except ValidationError as exc:
            raise InvalidAction(f"invalid action: {first_error(exc)}") from None

    def _check_against_scene(self, action: CutRopeAction) -> None:
        scene = self._scene()
        if scene is None or action.name == "sleep":
            return
        kind = OBJECT_OF[action.name]
        if action.id in scene.allowed(action.name):
            return
        if not 1 <= action.id <= scene.count(action.name):
            have = scene.count(action.name)
            listing = f"ids 1 to {have}" if have else f"no {kind}s"
            raise InvalidAction(f"there is no {kind} {action.id} in this level (it has {listing})")
        for name, ident, why in scene.reasons:
            if name == action.name and ident == action.id:
                raise InvalidAction(f"{kind} {action.id} {why}")
        raise InvalidAction(f"{kind} {action.id} cannot be used now")

    # ---- the discretized space -----------------------------------------------------------------------------------
    def actions(self) -> list[CutRopeAction]:
        """Every action of the discretized space that is valid now (all sleeps; each usable object; taps 1–5)."""
        scene = self._scene() or SceneView()
        out = [CutRopeAction(name="cut_pin", id=i) for i in scene.pins]
        out += [CutRopeAction(name="cut_active_pin", id=i) for i in scene.active_pins]
        out += [CutRopeAction(name="pop_bubble", id=i) for i in scene.bubbles]
        out += [
            CutRopeAction(name="tap_air_cushion", id=i, times=t) for i in scene.air_cushions for t in range(1, 6)
        ]
        out += [CutRopeAction(name="sleep", seconds=s) for s in SLEEP_CHOICES]
        return out

    def sample(self, rng: np.random.Generator) -> CutRopeAction:
        choices = self.actions()
        return choices[int(rng.integers(len(choices)))]

    def neighbors(self, action: CutRopeAction, j: int, rng: np.random.Generator) -> list[CutRopeAction]:
        """Same object with other tap counts, or sleeps 0.5 s and 1 s longer and shorter; other objects of the kind."""
        if action.name == "sleep":
            candidates = [
                CutRopeAction(name="sleep", seconds=round(action.seconds + d, 1))
                for d in (-2 * NEIGHBOR_SLEEP_STEP, -NEIGHBOR_SLEEP_STEP, NEIGHBOR_SLEEP_STEP, 2 * NEIGHBOR_SLEEP_STEP)
                if SLEEP_MIN <= action.seconds + d <= SLEEP_MAX
            ]
        elif action.name == "tap_air_cushion":
            candidates = [action.model_copy(update={"times": t}) for t in range(1, 6) if t != action.times]
        else:
            scene = self._scene()
            ids = scene.allowed(action.name) if scene is not None else ()
            candidates = [CutRopeAction(name=action.name, id=i) for i in ids if i != action.id]
        if len(candidates) <= j:
            return candidates
        picks = rng.choice(len(candidates), size=j, replace=False)
        return [candidates[int(i)] for i in sorted(picks)]

    def distance(self, a: CutRopeAction, b: CutRopeAction) -> float:
        """1 between different kinds or objects; within one object, the tap or sleep difference scaled to 0..1."""
        if a.name != b.name:
            return 1.0
        if a.name == "sleep":
            return min(1.0, abs(a.seconds - b.seconds) / (SLEEP_MAX - SLEEP_MIN))
        if a.id != b.id:
            return 1.0
        if a.name == "tap_air_cushion":
            return abs(a.times - b.times) / (MAX_TAPS - 1)
        return 0.0

    def mock(self, rng: np.random.Generator, history: Sequence[HistoryEntry]) -> str:
        """DeepPHY's MOCK: a uniform choice among unused pins, active pins, air cushions and present bubbles
        (taps 1–5 uniform); a one-second sleep once nothing is left to act on."""
        choices = _mock_choices(self._scene() or SceneView())
        if not choices:
            return self.format(CutRopeAction(name="sleep", seconds=1.0))
        name, ident = choices[int(rng.integers(len(choices)))]
        times = int(rng.integers(1, MAX_TAPS + 1)) if name == "tap_air_cushion" else None
        return self.format(CutRopeAction(name=name, id=ident, times=times))

    @property
    def mock_invalid_share(self) -> float:
        """The share of MOCK's answers that do not parse in the current state: an unused active pin is one of its
        choices before it holds a rope, when naming it is invalid (DeepPHY's MOCK does the same)."""
        scene = self._scene() or SceneView()
        choices = _mock_choices(scene)
        ropeless = [i for name, i in choices if name == "cut_active_pin" and i not in scene.active_pins]
        return len(ropeless) / len(choices) if choices else 0.0


def _mock_choices(scene: SceneView) -> list[tuple[str, int]]:
    """(action name, id) of every object MOCK may pick now, in the order its draw indexes them."""
    choices = [("cut_pin", i) for i in scene.pins]
    choices += [("cut_active_pin", i) for i in scene.unused_active_pins]
    choices += [("tap_air_cushion", i) for i in scene.air_cushions]
    choices += [("pop_bubble", i) for i in scene.bubbles]
    return choices


def _integer(key: str, value: str) -> int:
    number = float(value)
    if number != int(number):
        raise InvalidAction(f"{key} must be a whole number, got {value}")
    return int(number)
