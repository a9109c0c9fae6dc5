"""`PhysicsEnv`: the gymnasium Env every benchmark environment subclasses, so that a new one is short to write.

A subclass supplies its task set (`tasks`, see `icprl_core.tasks`), the physics and drawing (`_load`, `_apply`, `_idle`, `_render_raw`, `_render_annotated`,
`_state_text`); this class does the rest: parsing the action text through the codec, the attempt/step protocol and
its termination, `info` (valid, error, solved, progress, keyframes), the observation (raw, annotated, text), and
`snapshot()`/`restore()` by deterministic replay (override them where the engine can copy its state faster).
"""

from __future__ import annotations

import json
import string
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from icprl_core.models import Action, BenchmarkProtocol, Observation
from icprl_core.protocols import ActionCodec, InvalidAction, TaskSet
from icprl_core.tasks import UnknownTask

KEYFRAMES = 5
TEXT_CHARSET = string.printable  # gymnasium's Text space defaults to alphanumerics only
MAX_TEXT = 8192
_PRINTABLE = frozenset(TEXT_CHARSET)
BLANK_IMAGE = np.zeros((1, 1, 3), np.uint8)


@dataclass
class StepOutcome:
    """What the physics of one step produced. `events` are short sentences about what happened (history, annotation)."""

    solved: bool = False
    progress: float = 0.0
    terminated: bool = False
    keyframes: list[np.ndarray] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ReplaySnapshot:
    """The default snapshot: the task and the actions taken since reset, enough to rebuild a deterministic world."""

    task_id: str
    actions: tuple[Any, ...]
    steps: int
    done: bool


def start(env: Any, task_id: str, seed: int | None = None) -> dict[str, Any]:
    """Reset an env to a task, skipping the observation where the env can (PhysicsEnv.begin); returns the info."""
    if hasattr(env, "begin"):
        return env.begin(task_id, seed)
    return env.reset(seed=seed, options={"task_id": task_id})[1]


def act(env: Any, action: Any) -> tuple[float, bool, bool, dict[str, Any]]:
    """(reward, terminated, truncated, info) of a step, skipping the observation where the env can (PhysicsEnv.act)."""
    if hasattr(env, "act"):
        return env.act(action)
    return env.step(action)[1:]


class Simulator:
    """What a world model may do with the live env of a decision (the oracle does): try an action from the current
    state and get its step's info, the world then put back. Policies and world models see data and this, never the
    env itself."""

    def __init__(self, env: Any) -> None:
        self._env = env

    def outcome(self, action_text: str) -> dict[str, Any]:
        env = self._env
        snapshot, keep = env.snapshot(), env.record_keyframes
        env.record_keyframes = False
        try:
            return act(env, action_text)[3]
        finally:
            env.restore(snapshot)
            env.record_keyframes = keep


def keyframe_indices(total: int, n: int = KEYFRAMES) -> list[int]:
    """n uniformly spaced indices into `total` post-action frames, ending on the last one (repeats when total < n)."""
    if total <= 0:
        return []
    return [min(total - 1, max(0, round((i + 1) * total / n) - 1)) for i in range(n)]


class PhysicsEnv(gymnasium.Env):
    """Base of the benchmark's environments. One gymnasium episode is one attempt, except where the state carries over
    between attempts (`protocol.resets_between_attempts` false): there it is the whole game and each step an attempt."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    protocol: BenchmarkProtocol
    codec: ActionCodec
    tasks: TaskSet
    image_shape: tuple[int, int] = (256, 256)
    default_split: str = "test"

    def __init__(self, render_mode: str | None = "rgb_array", record_keyframes: bool = True) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, not {render_mode!r}")
        self.render_mode = render_mode
        self.record_keyframes = record_keyframes
        self._observation_space: spaces.Dict | None = None
        self.action_space = spaces.Text(MAX_TEXT, min_length=0, charset=TEXT_CHARSET)
        self.task_id: str | None = None
        self._actions: list[Any] = []
        self._steps = 0
        self._done = False
        self._observation: Observation | None = None

    @property
    def observation_space(self) -> spaces.Dict:
        """gymnasium's observation space, made when first read: its image Box holds arrays of the image's size that
        the runner (one env per episode of a batch) never reads."""
        if self._observation_space is None:
            h, w = self.image_shape
            image = spaces.Box(0, 255, (h, w, 3), np.uint8)
            text = spaces.Text(MAX_TEXT, min_length=0, charset=TEXT_CHARSET)
            self._observation_space = spaces.Dict({"image": image, "annotated": image, "text": text})
        return self._observation_space

    @observation_space.setter
    def observation_space(self, space: spaces.Dict) -> None:
        self._observation_space = space

    # ---- what a subclass supplies -------------------------------------------------------------------------------
    def task_ids(self, split: str = "test") -> list[str]:
        """The task ids of a split, in the split's fixed order; `UnknownSplit` names the splits there are."""
        return self.tasks.ids(split)

    def solutions(self, task_id: str) -> list[tuple[str, ...]]:
        """The recorded solving plays of a task (`icprl_core.tasks`), for curation and the conformance kit."""
        return self.tasks.solutions(task_id)

    def _load(self, task_id: str) -> None:
        """Build the world of a task (one the task set holds) in its initial state. An env whose prompts or step
        count depend on the task sets `self.protocol` here: the runner reads it after each reset."""
        raise NotImplementedError

    def _apply(self, action: Action) -> StepOutcome:
        """Carry out a valid action and run the physics for the step's window."""
        raise NotImplementedError

    def _idle(self) -> StepOutcome:
        """Run the step's window with no action (an invalid action inside a multi-step attempt)."""
        return StepOutcome(progress=self._progress())

    def _progress(self) -> float:
        """How close the current state is to success, 0..1."""
        return 0.0

    def _render_raw(self) -> np.ndarray:
        raise NotImplementedError

    def _render_annotated(self, raw: np.ndarray) -> np.ndarray:
        return raw

    def _state_text(self) -> str:
        return ""

    # ---- gymnasium ----------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        task_id = (options or {}).get("task_id")
        if task_id is None:
            ids = self.task_ids(self.default_split)
            task_id = ids[int(self.np_random.integers(len(ids)))]
        info = self.begin(str(task_id))
        return self._gym_observation(), info

    def begin(self, task_id: str, seed: int | None = None) -> dict[str, Any]:
        """`reset` to a task without building the gymnasium observation (no rendering): what the runner, curation
        and replays use, since they read `observation` only when a model looks at it."""
        if seed is not None:
            super().reset(seed=seed)
        if task_id not in self.tasks:
            raise UnknownTask.of(self.protocol.name, task_id, self.tasks)
        self._load(task_id)
        self.task_id = task_id
        self._actions = []
        self._steps = 0
        self._done = False
        self._observation = None
        return {"task_id": self.task_id, "progress": self._progress()}

    def step(self, action: Any):
        reward, terminated, truncated, info = self.act(action)
        return self._gym_observation(), reward, terminated, truncated, info

    def act(self, action: Any) -> tuple[float, bool, bool, dict[str, Any]]:
        """`step` without building the gymnasium observation (no rendering): what the runner, oracles and replays
        use, since they read `observation` only when they need it."""
        if self.task_id is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("this episode has ended: call reset() before stepping again")
        parsed, text, error = self._parse(action)
        self._steps += 1
        outcome = None
        if parsed is not None:
            try:
                outcome = self._apply(parsed)
            except InvalidAction as exc:  # only the live state can tell (an object already used up, say)
                parsed, error = None, str(exc)
        if outcome is None and self.protocol.max_steps_per_attempt > 1:
            outcome = self._idle()  # the world runs on for the step's window as if nothing were done
        elif outcome is None:
            outcome = StepOutcome(progress=self._progress())
        self._actions.append(parsed)
        self._observation = None
        limit = (
            self.protocol.max_steps_per_attempt
            if self.protocol.resets_between_attempts
            else self.protocol.max_attempts * self.protocol.max_steps_per_attempt
        )
        single = self.protocol.max_steps_per_attempt == 1 and self.protocol.resets_between_attempts
        terminated = bool(outcome.solved or outcome.terminated or single)
        truncated = bool(not terminated and self._steps >= limit)
        self._done = terminated or truncated
        info = {
            "valid": parsed is not None,
            "error": error,
            "solved": bool(outcome.solved),
            "progress": float(np.clip(outcome.progress, 0.0, 1.0)),
            "keyframes": outcome.keyframes,
            "action_text": text,
            "events": list(outcome.events),
            **outcome.info,
        }
        return float(outcome.solved), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        return self._render_raw()

    # ---- benchmark additions ------------------------------------------------------------------------------------
    @property
    def observation(self) -> Observation:
        """The current observation as the agent sees it (computed once per state)."""
        if self._observation is None:
            raw = self._render_raw()
            self._observation = Observation(image=raw, annotated=self._render_annotated(raw), text=self._state_text())
        return self._observation

    @property
    def text_observation(self) -> Observation:
        """The observation with blank images, drawing nothing: what a model that declares `uses_images = False`
        gets."""
        return Observation(image=BLANK_IMAGE, annotated=BLANK_IMAGE, text=self._state_text())

    def snapshot(self) -> Any:
        return ReplaySnapshot(self.task_id or "", tuple(self._actions), self._steps, self._done)

    def restore(self, snapshot: Any) -> None:
        if not isinstance(snapshot, ReplaySnapshot):
            raise TypeError(f"not a snapshot of this env: {type(snapshot).__name__}")
        keep = self.record_keyframes
        self.record_keyframes = False
        try:
            self._load(snapshot.task_id)
            self.task_id = snapshot.task_id
            for action in snapshot.actions:
                if action is None:
                    self._idle()
                else:
                    self._apply(action)
        finally:
            self.record_keyframes = keep
        self._actions = list(snapshot.actions)
        self._steps = snapshot.steps
        self._done = snapshot.done
        self._observation = None

    def _parse(self, action: Any) -> tuple[Action | None, str, str | None]:
        """(action, canonical or raw text, error). Accepts action text, a JSON-able dict or an Action."""
        try:
            if isinstance(action, Action):  # structured actions are untrusted too: check them through the codec
                parsed = self.codec.parse(self.codec.format(action))
            elif isinstance(action, (dict, list)):
                parsed = self.codec.parse(json.dumps(action))
            else:
                parsed = self.codec.parse(str(action))
        except InvalidAction as exc:
            return None, str(action), str(exc)
        return parsed, self.codec.format(parsed), None

    def _gym_observation(self) -> dict[str, Any]:
        obs = self.observation
        text = "".join(c for c in obs.text if c in _PRINTABLE)[:MAX_TEXT]
        return {"image": obs.image, "annotated": obs.annotated, "text": text}
