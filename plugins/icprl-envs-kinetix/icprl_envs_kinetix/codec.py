"""Text ↔ action for Kinetix: a JSON vector with one entry per active motor binding (0 off, 1 forward, 2 reverse),
then one per active thruster binding (0 off, 1 on).

The codec belongs to one level, because the active bindings differ per level; the env builds one per task. Model
output is parsed, never evaluated. Unlike DeepPHY, a vector of the wrong length or with a wrong value is invalid with
a message that says so (DeepPHY silently sent a zero action). The full Kinetix vector by binding slot,
`{"motors": [m0, m1, m2, m3], "thrusters": [t0, t1]}`, is accepted too (non-VLM agents, replaying reference data);
slots that drive nothing in the level are ignored, as Kinetix ignores them, and canonical text drops them.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydantic import Field

from icprl_core.models import Action, HistoryEntry
from icprl_core.protocols import InvalidAction
from icprl_core.validation import untrusted_json

MOTOR_CHOICES = 3  # 0 off, 1 forward (+1), 2 reverse (−1)
THRUSTER_CHOICES = 2  # 0 off, 1 on
MOTOR_SLOTS = 4  # Kinetix's num_motor_bindings
THRUSTER_SLOTS = 2  # Kinetix's num_thruster_bindings
_JSON_SPAN = re.compile(r"\{[^{}]*\}|\[[^\[\]]*\]")


class KinetixAction(Action):
    """One decision by binding slot (Kinetix's MULTI_DISCRETE layout), held for the decision's 16 env steps."""

    motors: tuple[int, int, int, int] = Field(default=(0, 0, 0, 0))
    thrusters: tuple[int, int] = Field(default=(0, 0))


class KinetixCodec:
    """The action format of one level, given its active motor and thruster binding slots."""

    epsilon = 0.5  # d_A is the share of active entries that differ: ε keeps curated failures at least half apart

    def __init__(
        self,
        motor_slots: Sequence[int] = range(MOTOR_SLOTS),
        thruster_slots: Sequence[int] = range(THRUSTER_SLOTS),
        deepphy_counts: tuple[int, int] | None = None,
    ) -> None:
        self.motor_slots = tuple(motor_slots)
        self.thruster_slots = tuple(thruster_slots)
        if not all(0 <= s < MOTOR_SLOTS for s in self.motor_slots) or not all(
            0 <= s < THRUSTER_SLOTS for s in self.thruster_slots
        ):
            raise ValueError("binding slot out of range")
        self.deepphy_counts = deepphy_counts or (len(self.motor_slots), len(self.thruster_slots))
        self.length = len(self.motor_slots) + len(self.thruster_slots)

    @property
    def instructions(self) -> str:
        names = [f"M{i + 1}" for i in range(len(self.motor_slots))] + [
            f"T{i + 1}" for i in range(len(self.thruster_slots))
        ]
        example = json.dumps([1] * len(self.motor_slots) + [0] * len(self.thruster_slots))
        parts = []
        if self.motor_slots:
            parts.append("each motor entry is 0 (off), 1 (forward) or 2 (reverse)")
        if self.thruster_slots:
            parts.append("each thruster entry is 0 (off) or 1 (on)")
        return (
            f"Answer with a JSON list of exactly {self.length} integers, in the order [{', '.join(names)}]: "
            f"{'; '.join(parts)}. Example: {example}"
        )

    # ---- text ↔ action ------------------------------------------------------------------------------------------
    def parse(self, text: str) -> KinetixAction:
        value = self._json(text)
        if isinstance(value, dict) and set(value) == {"action"}:
            value = value["action"]
        if isinstance(value, dict):
            return self._from_slots(value)
        if not isinstance(value, list):
            raise InvalidAction(f"expected a JSON list of {self.length} integers, got {type(value).__name__}")
        if len(value) != self.length:
            raise InvalidAction(
                f"expected {self.length} entries ({len(self.motor_slots)} motors, {len(self.thruster_slots)} "
                f"thrusters), got {len(value)}"
            )
        n = len(self.motor_slots)
        motors, thrusters = [0] * MOTOR_SLOTS, [0] * THRUSTER_SLOTS
        for k, entry in enumerate(value):
            is_motor = k < n
            label = f"M{k + 1}" if is_motor else f"T{k - n + 1}"
            choices = MOTOR_CHOICES if is_motor else THRUSTER_CHOICES
            _check_entry(entry, choices, label)
            if is_motor:
                motors[self.motor_slots[k]] = entry
            else:
                thrusters[self.thruster_slots[k - n]] = entry
        return KinetixAction(motors=tuple(motors), thrusters=tuple(thrusters))

    def _from_slots(self, value: dict[str, Any]) -> KinetixAction:
        """The full Kinetix vector by binding slot; entries past the slots Kinetix has are dropped, as Kinetix does."""
        unknown = set(value) - {"motors", "thrusters"}
        if unknown:
            raise InvalidAction(f"unknown keys {sorted(unknown)}; expected 'motors' and 'thrusters'")
        motors = value.get("motors", [0] * MOTOR_SLOTS)
        thrusters = value.get("thrusters", [0] * THRUSTER_SLOTS)
        if not isinstance(motors, list) or len(motors) != MOTOR_SLOTS:
            raise InvalidAction(f"'motors' must be a list of {MOTOR_SLOTS} integers")
        if not isinstance(thrusters, list) or len(thrusters) < THRUSTER_SLOTS:
            raise InvalidAction(f"'thrusters' must be a list of at least {THRUSTER_SLOTS} integers")
        thrusters = thrusters[:THRUSTER_SLOTS]
        for s, entry in enumerate(motors):
            _check_entry(entry, MOTOR_CHOICES, f"motor slot {s}")
        for s, entry in enumerate(thrusters):
            _check_entry(entry, MOTOR_CHOICES, f"thruster slot {s}")  # Kinetix: any non-zero thruster value is on
        thrusters = [min(entry, 1) for entry in thrusters]
        return self.canonical(KinetixAction(motors=tuple(motors), thrusters=tuple(thrusters)))

    def _json(self, text: str) -> Any:
        text = text.strip()
        try:
            return untrusted_json(text)
        except ValueError:  # JSONDecodeError, too deep, or an integer past Python's digit limit
            pass
        spans = _JSON_SPAN.findall(text)
        for span in reversed(spans):  # the answer is usually the last JSON value in a reasoned reply
            try:
                return untrusted_json(span)
            except ValueError:
                continue
        raise InvalidAction(f"no JSON list found; {self.instructions}")

    def canonical(self, action: KinetixAction) -> KinetixAction:
        """The same action with the slots that drive nothing in this level set to 0."""
        motors = tuple(action.motors[s] if s in self.motor_slots else 0 for s in range(MOTOR_SLOTS))
        thrusters = tuple(action.thrusters[s] if s in self.thruster_slots else 0 for s in range(THRUSTER_SLOTS))
        return KinetixAction(motors=motors, thrusters=thrusters)

    def vector(self, action: KinetixAction) -> list[int]:
        """The compact vector: active motor bindings, then active thruster bindings."""
        return [action.motors[s] for s in self.motor_slots] + [action.thrusters[s] for s in self.thruster_slots]

    def from_vector(self, vector: Sequence[int]) -> KinetixAction:
        return self.parse(json.dumps([int(v) for v in vector]))

    def format(self, action: Action) -> str:
        if not isinstance(action, KinetixAction):
            raise InvalidAction(f"not a Kinetix action: {type(action).__name__}")
        return json.dumps(self.vector(action))

    # ---- the discretized space ----------------------------------------------------------------------------------
    def actions(self) -> list[KinetixAction]:
        """Every action of the level's discretized space, in vector order."""
        ranges = [range(MOTOR_CHOICES)] * len(self.motor_slots) + [range(THRUSTER_CHOICES)] * len(self.thruster_slots)
        return [self.from_vector(v) for v in itertools.product(*ranges)]

    def sample(self, rng: np.random.Generator) -> KinetixAction:
        motors = rng.integers(0, MOTOR_CHOICES, size=len(self.motor_slots))
        thrusters = rng.integers(0, THRUSTER_CHOICES, size=len(self.thruster_slots))
        return self.from_vector([*motors, *thrusters])

    def neighbors(self, action: Action, j: int, rng: np.random.Generator) -> list[KinetixAction]:
        """B_δ(a): the actions that differ from a in exactly one entry, j of them drawn without replacement."""
        vector = self.vector(action)
        choices = [MOTOR_CHOICES] * len(self.motor_slots) + [THRUSTER_CHOICES] * len(self.thruster_slots)
        pool = [
            self.from_vector(vector[:k] + [value] + vector[k + 1 :])
            for k, n in enumerate(choices)
            for value in range(n)
            if value != vector[k]
        ]
        if j >= len(pool):
            return pool
        return [pool[i] for i in sorted(rng.choice(len(pool), size=j, replace=False))]

    def distance(self, a: Action, b: Action) -> float:
        """Share of active entries that differ (0..1)."""
        va, vb = self.vector(a), self.vector(b)
        if not va:
            return 0.0
        return sum(x != y for x, y in zip(va, vb, strict=True)) / len(va)

    def mock(self, rng: np.random.Generator, history: Sequence[HistoryEntry]) -> str:
        """DeepPHY's MOCK answer, quirks kept: one value per `motor_on` joint of the level file (active or not) and per
        active thruster, padded to Kinetix's slots; values past the sixth entry fall off, as in Kinetix."""
        joints, thrusters = self.deepphy_counts
        vector = [*rng.integers(0, MOTOR_CHOICES, size=joints)] + [0] * max(0, MOTOR_SLOTS - joints)
        vector += [*rng.integers(0, THRUSTER_CHOICES, size=thrusters)] + [0] * max(0, THRUSTER_SLOTS - thrusters)
        vector = [int(v) for v in vector]
        return json.dumps({"motors": vector[:MOTOR_SLOTS], "thrusters": vector[MOTOR_SLOTS:]})


def codec_for_level(level) -> KinetixCodec:
    """The codec of a `Level`: its active motor and thruster bindings, and DeepPHY's counts for MOCK."""
    return KinetixCodec(level.motor_bindings(), level.thruster_bindings(), level.deepphy_counts())


def _check_entry(entry: Any, choices: int, label: str) -> None:
    if isinstance(entry, bool) or not isinstance(entry, int) or not 0 <= entry < choices:
        allowed = ", ".join(str(v) for v in range(choices))
        raise InvalidAction(f"{label} must be one of {allowed}, got {json.dumps(entry)}")
