"""I-PHYRE's prompts, as `string.Template` files in `prompts/` (DeepPHY's VLA and world-model formats)."""

from __future__ import annotations

from icprl_core.models import PromptPieces
from icprl_core.prompting import PromptTemplates

TEMPLATES = PromptTemplates(__package__)
fill = TEMPLATES.fill


def prompt_pieces(max_time: float, action_format: str) -> PromptPieces:
    """The env's `PromptPieces`: system and task filled in, the VLA and WM templates left with their placeholders
    ($state, $history, $attempt, $max_attempts, $action) for the runner."""
    return TEMPLATES.pieces(action_format=action_format, max_time=f"{max_time:g}")
