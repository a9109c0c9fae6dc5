"""Untrusted input that pydantic refused (a task file, a level, an answer's JSON, a request, an option), said in one
line: pydantic's own text spans several; and untrusted JSON decoded without recursing to the interpreter's limit."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from pydantic import ValidationError

MAX_JSON_DEPTH = 256  # brackets deep: far above any action, task file or level, far below the recursion limit


class TooDeep(ValueError):
    """JSON whose brackets nest deeper than MAX_JSON_DEPTH, refused before it is decoded."""


def first_error(exc: ValidationError) -> str:
    """The first problem, where it is and what is wrong (`where: what`), and how many more there are."""
    error = exc.errors()[0]
    where = ".".join(map(str, error["loc"]))
    message = " ".join(error["msg"].removeprefix("Value error, ").split())
    more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    return f"{where}: {message}{more}" if where else f"{message}{more}"


def one_line(exc: Exception) -> str:
    """`first_error` of a ValidationError, else the first line of the error's own text."""
    if isinstance(exc, ValidationError):
        return first_error(exc)
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def integer(name: str, value: object) -> int:
    """An option that must be a whole number (the command line hands options over as text: "4" is 4, "2.5" and "two"
    are refused), or ValueError naming it in one line."""
    try:
        number = int(value)
        whole = number == float(value)
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return number


def bracket_depth(data: str | bytes) -> int:
    """How deep the brackets of `data` nest, those inside strings counted too: an upper bound of its JSON's depth,
    from its bytes alone."""
    raw = memoryview(data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data).cast("B")
    depth = deepest = 0
    for start in range(0, len(raw), 1 << 20):  # a megabyte at a time: a task file may hold hundreds
        codes = np.frombuffer(raw[start : start + (1 << 20)], dtype=np.uint8)
        steps = np.isin(codes, (91, 123)).astype(np.int64) - np.isin(codes, (93, 125))  # [ { up, ] } down
        running = np.cumsum(steps) + depth
        deepest, depth = max(deepest, int(running.max())), int(running[-1])
    return deepest


def untrusted_json(data: str | bytes, **options: Any) -> Any:
    """json.loads of untrusted text (`options` are its own). Brackets nested past MAX_JSON_DEPTH are refused first
    (TooDeep): the C decoder would recurse to the interpreter's limit, and whatever runs meanwhile, a finalizer the
    garbage collector calls say, would fail too. Its other failures are json.loads's: ValueError (JSONDecodeError, an
    integer past Python's digit limit)."""
    opened = sum(map(data.count, ("[", "{") if isinstance(data, str) else (b"[", b"{")))
    if opened > MAX_JSON_DEPTH and (depth := bracket_depth(data)) > MAX_JSON_DEPTH:
        raise TooDeep(f"JSON nested too deeply ({depth} brackets deep; at most {MAX_JSON_DEPTH})")
    return json.loads(data, **options)
