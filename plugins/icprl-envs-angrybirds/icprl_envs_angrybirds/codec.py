"""Text ↔ shot: `[shoot(angle=45, power=0.8)]`, or the JSON object `{"angle": 45, "power": 0.8}`.

Model output is untrusted. The text is size- and nesting-checked before anything else, then read with Python's `ast`
*parser* only, restricted to one call of `shoot` with literal keyword arguments; nothing is ever evaluated. Other
calls, attributes, names, expressions, several statements or extra arguments are invalid with a message that says so.
The discretized space is angle in whole degrees 0–90 and power in steps of 0.01 (a parsed value is rounded to them).
"""

from __future__ import annotations

import ast
import functools
import math
import re
from collections.abc import Sequence

import numpy as np
from pydantic import Field

from icprl_core.answers import json_object
from icprl_core.models import Action, HistoryEntry
from icprl_core.protocols import InvalidAction

from icprl_envs_angrybirds.prompts import fill

MAX_TEXT = 8192
MAX_CALL = 200  # characters of the bracketed call itself
MAX_NESTING = 8
ANGLE_MAX = 90
POWER_STEPS = 100  # power grid 0.01
ANGLE_DELTA = 5  # perturbation neighborhood B_δ: angle ±5°, power ±0.1 (SPEC §4)
POWER_DELTA = 0.1
MOCK_POWER = (0.5, 1.0)  # DeepPHY's MOCK: angle ~ U(0, 90), power ~ U(0.5, 1.0)
_BRACKETED = re.compile(r"\[([^\[\]]*)\]")
_FENCE = re.compile(r"^```[a-zA-Z]*\s*|\s*```$")


class Shot(Action):
    """One launch: angle in degrees above the horizontal toward the pigs, power = share of the full pull."""

    angle: int = Field(ge=0, le=ANGLE_MAX)
    power: float = Field(ge=0.0, le=1.0)


@functools.cache
def all_shots() -> tuple[Shot, ...]:
    """The discretized space, built once per process: the torch policy and curation ask for it at every decision,
    and building the 9,191 validated Shots took about 60 ms each time (0.06 ms to copy the list)."""
    return tuple(Shot(angle=a, power=p / POWER_STEPS) for a in range(ANGLE_MAX + 1) for p in range(POWER_STEPS + 1))


def _nesting(text: str) -> int:
    depth = deepest = 0
    for char in text:
        if char in "([{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in ")]}":
            depth -= 1
    return deepest


def _number(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidAction(f"{name} must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise InvalidAction(f"{name} must be finite")
    return float(value)


def make_shot(angle: object, power: object) -> Shot:
    """A validated shot on the discretized grid, or InvalidAction naming the bad value."""
    angle_value, power_value = _number("angle", angle), _number("power", power)
    if not 0 <= angle_value <= ANGLE_MAX:
        raise InvalidAction(f"angle must be between 0 and {ANGLE_MAX} degrees, got {angle_value:g}")
    if not 0 <= power_value <= 1:
        raise InvalidAction(f"power must be between 0 and 1, got {power_value:g}")
    return Shot(angle=int(round(angle_value)), power=round(power_value * POWER_STEPS) / POWER_STEPS)


def _literal(node: ast.expr, name: str) -> object:
    """A keyword value that is a plain number (a leading minus allowed, so that -5 gets a range message)."""
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) and isinstance(
            node.operand, ast.Constant):
        value = node.operand.value
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.Constant):
        return node.value
    raise InvalidAction(f"{name} must be a literal number, not an expression ({type(node).__name__})")


def _parse_call(source: str) -> Shot:
    if len(source) > MAX_CALL:
        raise InvalidAction(f"the shot is too long ({len(source)} characters; expected [shoot(angle=A, power=P)])")
    try:
        tree = ast.parse(source.strip(), mode="exec")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        raise InvalidAction(f"not a shot: {type(exc).__name__} while reading {source[:60]!r}") from None
    if len(tree.body) != 1:
        raise InvalidAction(f"expected exactly one shoot(...) call, got {len(tree.body)} statements")
    statement = tree.body[0]
    if not isinstance(statement, ast.Expr) or not isinstance(statement.value, ast.Call):
        raise InvalidAction(f"expected a shoot(angle=A, power=P) call, got a {type(statement).__name__}")
    call = statement.value
    if not isinstance(call.func, ast.Name):
        raise InvalidAction(f"only shoot(...) is allowed, not a {type(call.func).__name__} call")
    if call.func.id != "shoot":
        raise InvalidAction(f"unknown action {call.func.id!r}; the only action is shoot(angle=A, power=P)")
    if call.args:
        raise InvalidAction("shoot takes keyword arguments only: shoot(angle=A, power=P)")
    names = [k.arg for k in call.keywords]
    if sorted(n or "**" for n in names) != ["angle", "power"]:
        raise InvalidAction(f"shoot needs exactly angle= and power=, got {', '.join(n or '**' for n in names)}")
    values = {k.arg: _literal(k.value, k.arg) for k in call.keywords}
    return make_shot(values["angle"], values["power"])


def _parse_json(text: str) -> Shot:
    data = json_object(text, 'with exactly "angle" and "power"')
    if set(data) != {"angle", "power"}:
        raise InvalidAction('the JSON form is an object with exactly "angle" and "power"')
    return make_shot(data["angle"], data["power"])


class AngryBirdsCodec:
    """The shot codec (SPEC §3): parse/format, the discretized space, B_δ neighbors, distance, DeepPHY's MOCK."""

    epsilon = 1.0  # d_A ≥ one perturbation step
    instructions = fill("action_format")

    def parse(self, text: str) -> Shot:
        if not isinstance(text, str):
            raise InvalidAction(f"an action is text, got {type(text).__name__}")
        if len(text) > MAX_TEXT:
            raise InvalidAction(f"answer too long ({len(text)} characters, limit {MAX_TEXT})")
        text = _FENCE.sub("", text.strip())
        if _nesting(text) > MAX_NESTING:
            raise InvalidAction(f"answer nested deeper than {MAX_NESTING} brackets; expected [shoot(angle=A, power=P)]")
        if text.startswith("{"):
            return _parse_json(text)
        groups = _BRACKETED.findall(text)
        if len(groups) > 1:
            raise InvalidAction(f"expected one shot in square brackets, found {len(groups)}")
        if groups:
            return _parse_call(groups[0])
        if text.startswith("shoot"):
            return _parse_call(text)
        raise InvalidAction(f"no shot found; expected [shoot(angle=A, power=P)], got {text[:60]!r}")

    def format(self, action: Shot) -> str:
        return f"[shoot(angle={action.angle}, power={action.power:.2f})]"

    def actions(self) -> list[Shot]:
        """The whole discretized space: 91 angles × 101 powers (a copy of the one list, `all_shots`)."""
        return list(all_shots())

    def sample(self, rng: np.random.Generator) -> Shot:
        return Shot(angle=int(rng.integers(ANGLE_MAX + 1)), power=int(rng.integers(POWER_STEPS + 1)) / POWER_STEPS)

    def neighbors(self, action: Shot, j: int, rng: np.random.Generator) -> list[Shot]:
        """B_δ(a): angle ∈ {−5°, 0, +5°} × power ∈ {−0.1, 0, +0.1} inside the ranges, a itself excluded."""
        out = []
        for da in (-ANGLE_DELTA, 0, ANGLE_DELTA):
            for dp in (-POWER_DELTA, 0.0, POWER_DELTA):
                angle, power = action.angle + da, round(action.power + dp, 2)
                if (da or dp) and 0 <= angle <= ANGLE_MAX and 0.0 <= power <= 1.0:
                    out.append(Shot(angle=angle, power=power))
        if len(out) > j:
            out = [out[i] for i in sorted(rng.choice(len(out), size=j, replace=False))]
        return out

    def distance(self, a: Shot, b: Shot) -> float:
        """Chebyshev distance in perturbation steps: max(|Δangle|/5°, |Δpower|/0.1), so B_δ is d ≤ 1."""
        return max(abs(a.angle - b.angle) / ANGLE_DELTA, abs(a.power - b.power) / POWER_DELTA)

    def mock(self, rng: np.random.Generator, history: Sequence[HistoryEntry]) -> str:
        """DeepPHY's MOCK: angle ~ U(0, 90), power ~ U(0.5, 1.0)."""
        return self.format(make_shot(rng.uniform(0, ANGLE_MAX), rng.uniform(*MOCK_POWER)))
