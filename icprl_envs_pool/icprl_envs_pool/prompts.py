"""The pool env's prompts, as `string.Template` files in `prompts/` (DeepPHY's VLA and world-model formats)."""

from __future__ import annotations

import string
from functools import cache
from importlib import resources

from icprl_core.models import PromptPieces


@cache
def template(name: str) -> string.Template:
    """The template `prompts/<name>.txt`."""
    text = resources.files(__package__).joinpath("prompts", f"{name}.txt").read_text(encoding="utf-8")
    return string.Template(text.strip())


def fill(name: str, **values: object) -> str:
    """A template with some placeholders filled; the others stay for the runner (`safe_substitute`)."""
    return template(name).safe_substitute({k: str(v) for k, v in values.items()})


def prompt_pieces(max_shots: int) -> PromptPieces:
    """The env's `PromptPieces`: system, task and action format filled in, the VLA and WM templates left with the
    runner's placeholders ($state, $history, $attempt, $max_attempts, $action)."""
    system = fill("system")
    task = fill("task", max_shots=max_shots)
    action_format = fill("action_format")
    shared = {"system": system, "task": task, "action_format": action_format, "max_shots": max_shots}
    return PromptPieces(
        system=system,
        task=task,
        action_format=action_format,
        vla_template=fill("vla", **shared),
        wm_template=fill("wm", **shared),
    )
