"""`KinetixEnv`: Kinetix levels under DeepPHY's protocol — one attempt of at most 16 decisions, each held for 16
environment steps (256 in all), ending at the first green–blue (success) or green–red (failure) contact."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from icprl_core.env import PhysicsEnv, StepOutcome, keyframe_indices
from icprl_core.models import BenchmarkProtocol

from icprl_envs_kinetix.codec import KinetixAction, KinetixCodec, codec_for_level
from icprl_envs_kinetix.physics import EVENT_GOAL, EVENT_NAN, EVENT_NONE, EVENT_RED, KinetixWorld
from icprl_envs_kinetix.play import MAX_DECISIONS, REPEAT, run_window
from icprl_envs_kinetix.prompts import fill, prompt_pieces
from icprl_envs_kinetix.tasks import ENV_NAME, OfficialLevels, OwnLevels, official_level_dir

if TYPE_CHECKING:
    from icprl_envs_kinetix.render import SceneRenderer

IMAGE_SIZE = 320
OUTCOMES = {EVENT_GOAL: "success", EVENT_RED: "fail_red", EVENT_NAN: "nan_terminated", EVENT_NONE: "running"}


@cache
def protocol_for(action_format: str) -> BenchmarkProtocol:
    """DeepPHY's protocol, its prompts telling a level's action format (the level codec's instructions)."""
    return BenchmarkProtocol(
        name=ENV_NAME,
        max_attempts=1,
        max_steps_per_attempt=MAX_DECISIONS,
        default_strategy="lcb",
        prompts=prompt_pieces(MAX_DECISIONS, REPEAT, action_format),
    )


class KinetixEnv(PhysicsEnv):
    """Kinetix-style rigid-body control. Options: `task_set` ("own", the default, or "official"), `level_dir` (a
    folder of official-format levels in s/, m/, l/; implies "official"), `task_file` (another own-format set)."""

    protocol = protocol_for(KinetixCodec().instructions)
    image_shape = (IMAGE_SIZE, IMAGE_SIZE)
    default_split = "test"

    def __init__(
        self,
        task_set: str = "own",
        level_dir: str | Path | None = None,
        task_file: str | Path | None = None,
        render_mode: str | None = "rgb_array",
        record_keyframes: bool = True,
    ) -> None:
        super().__init__(render_mode=render_mode, record_keyframes=record_keyframes)
        if level_dir is not None or task_set == "official":
            if task_file is not None:
                raise ValueError("task_file is a set in the project's own format, not one of official levels")
            found = level_dir or official_level_dir()
            if found is None:
                raise FileNotFoundError(
                    "the official Kinetix levels need the kinetix-env distribution installed "
                    "(pip install --no-deps kinetix-env) or level_dir=PATH to its kinetix/levels folder"
                )
            self.levels: OfficialLevels | OwnLevels = OfficialLevels(found)
        elif task_set == "own":
            self.levels = OwnLevels(task_file)
        else:
            raise ValueError(f"task_set must be 'own' or 'official', not {task_set!r}")
        self.tasks = self.levels.index
        self.codec = KinetixCodec()
        self.world: KinetixWorld | None = None
        self._renderer: SceneRenderer | None = None
        self._controls = ""
        self.env_step = 0

    # ---- PhysicsEnv ---------------------------------------------------------------------------------------------
    def _load(self, task_id: str) -> None:
        level = self.levels.level(task_id)
        self.world = KinetixWorld(level)
        self._renderer = None
        self.codec = codec_for_level(level)
        self.protocol = protocol_for(self.codec.instructions)
        self._controls = self._describe_controls()
        self.env_step = 0

    @property
    def renderer(self) -> SceneRenderer | None:
        """The level's renderer, made on the first drawing (a run whose models read no image draws nothing)."""
        if self._renderer is None and self.world is not None:
            from icprl_envs_kinetix.render import SceneRenderer

            self._renderer = SceneRenderer(self.world, self.image_shape)
        return self._renderer

    def _apply(self, action: KinetixAction) -> StepOutcome:
        action = self.codec.canonical(action)
        return self._run(action, f"Set {self._describe(action)}.")

    def _idle(self) -> StepOutcome:
        return self._run(None, "Invalid action: every motor and thruster stayed off.")

    def _run(self, action: KinetixAction | None, first_event: str) -> StepOutcome:
        """One decision window (`play.run_window`), with the poses the keyframes need and the events it ended on."""
        world = self.world
        wanted = set(keyframe_indices(REPEAT))
        poses: dict[int, list] = {}

        def keep(k: int, event: int) -> None:
            if k in wanted or event != EVENT_NONE:
                poses[k] = world.poses()

        event, done_at = run_window(world, action, keep if self.record_keyframes else None)
        self.env_step += done_at
        events = [first_event]
        if event == EVENT_GOAL:
            events.append(f"A green shape touched a blue one at environment step {self.env_step}: solved.")
        elif event == EVENT_RED:
            events.append(f"A green shape touched a red one at environment step {self.env_step}: failed.")
        elif event != EVENT_NONE:
            events.append(f"The simulation became numerically invalid at environment step {self.env_step}: failed.")
        keyframes: list[np.ndarray] = []
        if self.record_keyframes:
            # early ends: the 5 frames spread over the steps that ran (the ones not recorded reuse the nearest kept)
            kept = sorted(poses)
            for i in keyframe_indices(done_at):
                nearest = min(kept, key=lambda k: (abs(k - i), -k))
                keyframes.append(self.renderer.raw(poses[nearest]))
        return StepOutcome(
            solved=event == EVENT_GOAL,
            progress=world.progress(),
            terminated=event != EVENT_NONE,
            keyframes=keyframes,
            events=events,
            info={"env_step": self.env_step, "outcome": OUTCOMES[event]},
        )

    def _describe(self, action: KinetixAction) -> str:
        words = {0: "off", 1: "forward", 2: "reverse"}
        parts = [f"M{i + 1} {words[action.motors[s]]}" for i, s in enumerate(self.codec.motor_slots)]
        parts += [f"T{i + 1} {'on' if action.thrusters[s] else 'off'}" for i, s in enumerate(self.codec.thruster_slots)]
        return ", ".join(parts)

    def _progress(self) -> float:
        return self.world.progress() if self.world is not None else 0.0

    def _render_raw(self) -> np.ndarray:
        if self.renderer is None:
            return np.zeros((*self.image_shape, 3), dtype=np.uint8)
        return self.renderer.raw()

    def _render_annotated(self, raw: np.ndarray) -> np.ndarray:
        return raw if self.renderer is None else self.renderer.annotated(raw)

    def _describe_controls(self) -> str:
        """What each entry of the level's action drives (the level's, fixed while it is played)."""
        level = self.world.level
        controls = []
        for i, slot in enumerate(self.codec.motor_slots):
            n = sum(1 for j in level.motor_joints() if level.env_state.joint[j].motor_binding == slot)
            controls.append(f"M{i + 1} drives {n} motor{'s' if n > 1 else ''}")
        for i, slot in enumerate(self.codec.thruster_slots):
            n = sum(1 for t in level.active_thrusters() if level.env_state.thruster[t].thruster_binding == slot)
            controls.append(f"T{i + 1} fires {n} thruster{'s' if n > 1 else ''}")
        return "; ".join(controls) or "no controls"

    def _state_text(self) -> str:
        if self.world is None:
            return ""
        return fill(
            "state",
            task_id=self.task_id or "",
            controls=self._controls,
            length=self.codec.length,
            decision=min(self._steps + 1, MAX_DECISIONS),
            max_decisions=MAX_DECISIONS,
            env_step=self.env_step,
            max_steps=MAX_DECISIONS * REPEAT,
            distance=f"{self.world.goal_distance():.2f}",
            initial_distance=f"{self.world.initial_distance:.2f}",
        )

    def __repr__(self) -> str:
        return f"KinetixEnv(task_set={type(self.levels).__name__}, task={self.task_id})"
