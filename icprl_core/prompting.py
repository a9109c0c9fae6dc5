"""Prompts for model backends, built from an env's templates (DeepPHY's VLA and WM formats) and the episode so far.

Every backend (transformers, OpenAI-compatible, ...) turns a `Prompt` into its own message format, so the wording and
the choice of images live in one place. Templates use `string.Template` placeholders: `$state`, `$history`,
`$attempt`, `$max_attempts` (VLA) and `$action` (WM), plus `$system`, `$task`, `$action_format`.
"""

from __future__ import annotations

import string
from functools import cache
from importlib import resources

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from icprl_core.models import DecisionRequest, HistoryEntry, PromptPieces, StepRecord, WorldModelQuery

RUNNER_PLACEHOLDERS = frozenset({"system", "task", "action_format", "state", "history", "attempt", "max_attempts"})
"""What the runner fills in the VLA template; the WM template may also use `$action`. Nothing else may be left."""


class PromptError(ValueError):
    """An env's prompt pieces still hold a `$placeholder` nobody fills: a model would read it literally."""


def unfilled_placeholders(pieces: PromptPieces) -> dict[str, list[str]]:
    """The placeholders left in each piece that nothing will fill (empty when the pieces are complete)."""
    allowed = {"vla_template": RUNNER_PLACEHOLDERS, "wm_template": RUNNER_PLACEHOLDERS | {"action"}}
    left = {}
    for name in ("system", "task", "action_format", "vla_template", "wm_template"):
        found = set(string.Template(getattr(pieces, name)).get_identifiers()) - allowed.get(name, frozenset())
        if found:
            left[name] = sorted(found)
    return left


def check_pieces(pieces: PromptPieces, env: str, task_id: str) -> None:
    """PromptError naming the env, the task and the first placeholder left, instead of a silently wrong prompt."""
    left = unfilled_placeholders(pieces)
    if left:
        piece, names = next(iter(left.items()))
        raise PromptError(f"{env} task {task_id!r}: its prompt still holds ${names[0]} (in {piece}); the env must fill "
                          "it for the task after reset")


class PromptTemplates:
    """An env's prompt files, `prompts/<name>.txt` inside its package: `system`, `task`, `action_format`, `vla`, `wm`.

    `pieces(**values)` fills what the env knows (its own placeholders, e.g. `$max_steps`) and leaves the runner's
    (`$state`, `$history`, `$attempt`, `$max_attempts`, `$action`) for `vla_prompt`/`wm_prompt`.
    """

    def __init__(self, package: str) -> None:
        self.package = package

    @cache
    def template(self, name: str) -> string.Template:
        text = resources.files(self.package).joinpath("prompts", f"{name}.txt").read_text(encoding="utf-8")
        return string.Template(text.strip())

    def fill(self, name: str, **values: object) -> str:
        """A template with some placeholders filled; the others stay (`safe_substitute`)."""
        return self.template(name).safe_substitute({k: str(v) for k, v in values.items()})

    def pieces(self, action_format: str | None = None, **values: object) -> PromptPieces:
        system = self.fill("system", **values)
        task = self.fill("task", **values)
        action_format = action_format if action_format is not None else self.fill("action_format", **values)
        shared = {**values, "system": system, "task": task, "action_format": action_format}
        return PromptPieces(
            system=system,
            task=task,
            action_format=action_format,
            vla_template=self.fill("vla", **shared),
            wm_template=self.fill("wm", **shared),
        )


class PromptImage(BaseModel):
    model_config = ConfigDict(arbitrary_types_allowed=True)

    label: str
    pixels: np.ndarray
    keep: bool = False  # the current observation is never dropped


class Prompt(BaseModel):
    """A system text, a user text and its images, current observation first, then history images, oldest first."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    system: str
    text: str
    images: list[PromptImage] = Field(default_factory=list)

    def within(self, max_images: int) -> Prompt:
        """The prompt with at most `max_images` images: the oldest history images go first, never the observation."""
        droppable = [i for i, image in enumerate(self.images) if not image.keep]
        excess = max(0, len(self.images) - max_images)
        drop = set(droppable[:excess])
        return self.model_copy(update={"images": [im for i, im in enumerate(self.images) if i not in drop]})

    def image_legend(self) -> str:
        return "\n".join(f"Image {i + 1}: {image.label}." for i, image in enumerate(self.images))


def history_text(history: list[HistoryEntry]) -> str:
    if not history:
        return "None yet."
    return "\n".join(f"Attempt {h.attempt}: {h.action_text} -> {h.outcome}" for h in history)


def steps_text(steps: list[StepRecord]) -> str:
    return "\n".join(
        f"Step {i + 1} of this attempt: {s.action_text} -> {'valid' if s.valid else 'invalid: ' + str(s.error)}"
        for i, s in enumerate(steps)
    )


def _observation_images(request: DecisionRequest) -> list[PromptImage]:
    obs = request.observation
    images = []
    if obs.initial is not None:  # a multi-step env: where the attempt began, beside where it is now
        images.append(PromptImage(label="the scene at the start of this attempt", pixels=obs.initial, keep=True))
    return images + [
        PromptImage(label="the current scene", pixels=obs.image, keep=True),
        PromptImage(label="the current scene, annotated", pixels=obs.annotated, keep=True),
    ]


def vla_prompt(request: DecisionRequest) -> Prompt:
    """The policy prompt: current observation, the history of failed attempts with their keyframes, the format."""
    pieces = request.protocol.prompts
    check_pieces(pieces, request.env, request.task_id)
    history = history_text(request.history)
    if request.steps:
        history += "\n" + steps_text(request.steps)
    images = _observation_images(request)
    for entry in request.history:
        for k, frame in enumerate(entry.keyframes):
            images.append(PromptImage(label=f"attempt {entry.attempt}, frame {k + 1} after the action", pixels=frame))
    text = string.Template(pieces.vla_template).safe_substitute(
        system=pieces.system,
        task=pieces.task,
        action_format=pieces.action_format,
        state=request.observation.text,
        history=history,
        attempt=request.attempt,
        max_attempts=request.protocol.max_attempts,
    )
    return Prompt(system=pieces.system, text=text, images=images)


def wm_prompt(query: WorldModelQuery) -> Prompt:
    """The world-model prompt: the observation and one candidate action; the reply is JSON with p_succ."""
    request = query.request
    pieces = request.protocol.prompts
    check_pieces(pieces, request.env, request.task_id)
    text = string.Template(pieces.wm_template).safe_substitute(
        system=pieces.system,
        task=pieces.task,
        action_format=pieces.action_format,
        state=request.observation.text,
        history=history_text(request.history),
        attempt=request.attempt,
        max_attempts=request.protocol.max_attempts,
        action=query.action_text,
    )
    return Prompt(system=pieces.system, text=text, images=_observation_images(request))
