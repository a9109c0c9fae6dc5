"""Reading a world model's reply: strict JSON `{"prediction": ..., "p_succ": ...}`, found robustly.

Replies are untrusted text. The JSON object may be bare, inside a ```json fence, or surrounded by reasoning; the last
object that has `p_succ` wins (models often restate a draft first). A reply cut off before its object closes is still
read when `"p_succ": <number>` is there. `p_succ` must be a probability: a number in [0, 1] or a percentage string
("70%"); anything else is an unusable reply, which becomes a failed prediction with the neutral score 0.5 (it neither
favours nor penalizes the action in search) and the reason in its text.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

from icprl_core.models import Prediction

NEUTRAL_P_SUCC = 0.5
_DECODER = json.JSONDecoder()
_FIELD = re.compile(r"""["']?p_succ["']?\s*[:=]\s*["']?([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)\s*(%?)""")


class UnusableReply(ValueError):
    """A reply that holds no usable p_succ; the message says why."""


def parse_prediction(text: str | None) -> Prediction:
    """The prediction a reply states, or a failed one with the neutral score and the reason."""
    try:
        p_succ, prediction = read_reply(text)
    except UnusableReply as exc:
        snippet = (text or "").strip().replace("\n", " ")[:120]
        return Prediction(p_succ=NEUTRAL_P_SUCC, text=f"unusable reply ({exc}): {snippet}", failed=True)
    return Prediction(p_succ=p_succ, text=prediction)


def read_reply(text: str | None) -> tuple[float, str]:
    """(p_succ, prediction text) from a reply, or `UnusableReply`."""
    if not text or not text.strip():
        raise UnusableReply("empty reply")
    objects = [obj for obj in _json_objects(text) if _key(obj, "p_succ") is not None]
    if objects:
        obj = objects[-1]
        p_succ = probability(obj[_key(obj, "p_succ")])
        prediction = obj.get(_key(obj, "prediction") or "prediction")
        return p_succ, prediction if isinstance(prediction, str) and prediction.strip() else text.strip()
    fields = _FIELD.findall(text)
    if not fields:
        raise UnusableReply("no JSON object with p_succ")
    number, percent = fields[-1]
    return probability(number + percent), text.strip()


def probability(value: Any) -> float:
    """A probability from a JSON value: a number in [0, 1], or a string of one, or a percentage string."""
    if isinstance(value, bool) or value is None:
        raise UnusableReply(f"p_succ is {value!r}, not a number")
    if isinstance(value, str):
        raw = value.strip()
        scale = 100.0 if raw.endswith("%") else 1.0
        try:
            value = float(raw.rstrip("%").strip()) / scale
        except ValueError:
            raise UnusableReply(f"p_succ is {raw[:30]!r}, not a number") from None
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UnusableReply(f"p_succ is {value!r}, not a finite number")
    if not 0.0 <= value <= 1.0:
        raise UnusableReply(f"p_succ {value} is outside [0, 1]")
    return float(value)


def _key(obj: dict[str, Any], name: str) -> str | None:
    """The key of `obj` that is `name` up to case and surrounding spaces."""
    return next((k for k in obj if isinstance(k, str) and k.strip().lower() == name), None)


def _json_objects(text: str) -> list[dict[str, Any]]:
    """Every JSON object that starts at some `{` of the text and parses, outermost ones, in order."""
    found: list[dict[str, Any]] = []
    at = text.find("{")
    while at != -1:
        try:
            value, end = _DECODER.raw_decode(text, at)
        except ValueError:
            at = text.find("{", at + 1)
            continue
        if isinstance(value, dict):
            found.append(value)
        at = text.find("{", end)
    return found
