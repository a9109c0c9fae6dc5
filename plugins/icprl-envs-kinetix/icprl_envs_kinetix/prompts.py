"""Kinetix's prompts, as `string.Template` files in `prompts/` (DeepPHY's VLA and world-model formats)."""

from __future__ import annotations

from icprl_core.models import PromptPieces
from icprl_core.prompting import PromptTemplates

TEMPLATES = PromptTemplates(__package__)
fill = TEMPLATES.fill


def prompt_pieces(max_decisions: int, repeat: int, action_format: str) -> PromptPieces:
    """The env's `PromptPieces` for one level: system, task and the level's action format (its codec's
    instructions) filled in, the VLA and WM templates left with the runner's placeholders ($state, $history,
    $attempt, $max_attempts, $action)."""
    return TEMPLATES.pieces(
        action_format=action_format, max_decisions=max_decisions, repeat=repeat, max_steps=max_decisions * repeat
    )
