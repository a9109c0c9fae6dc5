"""Reading the JSON form of an action from an untrusted answer: parsed, never evaluated, and every failure one line."""

from __future__ import annotations

import json
from typing import Any

from icprl_core.protocols import InvalidAction
from icprl_core.validation import TooDeep, untrusted_json


def _reject_constant(name: str) -> Any:
    raise InvalidAction(f"not valid JSON: {name} is not a finite number")


def json_object(text: str, form: str) -> dict[str, Any]:
    """The JSON object `text` holds, or InvalidAction; `form` says what the object should be, for the message."""
    try:
        data = untrusted_json(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise InvalidAction(f"not valid JSON: {exc.msg}") from None
    except TooDeep:
        raise InvalidAction("not valid JSON: nested too deeply") from None
    except InvalidAction:
        raise
    except ValueError as exc:  # an integer past Python's digit limit, say
        raise InvalidAction(f"not valid JSON: {str(exc).splitlines()[0][:120]}") from None
    if not isinstance(data, dict):
        raise InvalidAction(f"the JSON form is an object {form}")
    return data
