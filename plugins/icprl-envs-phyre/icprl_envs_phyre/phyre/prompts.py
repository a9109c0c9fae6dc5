"""PHYRE's prompts, as `string.Template` files in `prompts/` (DeepPHY's VLA and world-model formats)."""

from __future__ import annotations

from icprl_core.models import PromptPieces
from icprl_core.prompting import PromptTemplates

TEMPLATES = PromptTemplates(__package__)
fill = TEMPLATES.fill


def prompt_pieces(goal: str = "make the green object touch the goal object.") -> PromptPieces:
    """The env's `PromptPieces`: system, task and action format filled in, the VLA and WM templates left with their
    placeholders ($state, $history, $attempt, $max_attempts, $action) for the runner. The task's own goal sentence
    reaches the model through $state."""
    return TEMPLATES.pieces(goal=goal[:1].upper() + goal[1:])
