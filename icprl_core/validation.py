"""Untrusted input that pydantic refused (a task file, a level, an answer's JSON, a request, an option), said in one
line: pydantic's own text spans several."""

from __future__ import annotations

from pydantic import ValidationError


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
