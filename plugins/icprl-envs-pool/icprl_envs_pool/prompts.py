"""The pool env's prompts, as `string.Template` files in `prompts/` (DeepPHY's VLA and world-model formats)."""

from __future__ import annotations

from icprl_core.models import PromptPieces
from icprl_core.prompting import PromptTemplates

TEMPLATES = PromptTemplates(__package__)
fill = TEMPLATES.fill


def prompt_pieces(max_shots: int) -> PromptPieces:
    """The env's `PromptPieces`: system, task and action format filled in, the VLA and WM templates left with the
    runner's placeholders ($state, $history, $attempt, $max_attempts, $action)."""
    return TEMPLATES.pieces(max_shots=max_shots)
