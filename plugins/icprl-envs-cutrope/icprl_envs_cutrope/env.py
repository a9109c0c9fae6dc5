"""`CutRopeEnv`: the Cut-the-Rope-style gymnasium environment (DeepPHY's protocol: one attempt of at most 10 actions).

After each action the world runs on for a fixed window (`play.WINDOW`; a sleep for as long as it asks), or until the
candy is eaten or lost, before the next observation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from icprl_core.env import PhysicsEnv, StepOutcome, keyframe_indices
from icprl_core.models import BenchmarkProtocol, Observation

from icprl_envs_cutrope.codec import CutRopeAction, CutRopeCodec, SceneView
from icprl_envs_cutrope.levels import HEIGHT, WIDTH, Level
from icprl_envs_cutrope.physics import FPS, CutRopeWorld
from icprl_envs_cutrope.play import MAX_STEPS, WINDOW, scene_view, step_world, window_of
from icprl_envs_cutrope.prompts import prompt_pieces
from icprl_envs_cutrope.tasks import read_task_set, task_index


def draw(world: CutRopeWorld) -> np.ndarray:
    """The raw frame of a world; the drawing code (and PIL) loads with the first frame drawn."""
    from icprl_envs_cutrope.render import render_world

    return render_world(world)


class CutRopeEnv(PhysicsEnv):
    """Cut the Rope, headless and judged automatically: success is the candy reaching Om Nom's mouth."""

    protocol = BenchmarkProtocol(
        name="cutrope",
        max_attempts=1,
        max_steps_per_attempt=MAX_STEPS,
        default_strategy="lcb",
        prompts=prompt_pieces(MAX_STEPS, WINDOW),
    )
    image_shape = (HEIGHT, WIDTH)
    default_split = "test"

    def __init__(
        self, task_file: str | Path | None = None, render_mode: str | None = "rgb_array", record_keyframes: bool = True
    ) -> None:
        super().__init__(render_mode=render_mode, record_keyframes=record_keyframes)
        task_set = read_task_set(task_file)
        self._levels: dict[str, Level] = {level.id: level for level in (*task_set.levels, *task_set.train_levels)}
        self.tasks = task_index(task_set)
        self.world: CutRopeWorld | None = None
        self.codec = CutRopeCodec(self._scene_view)
        self._initial: tuple[str, np.ndarray] | None = None  # (level id, its first frame), drawn once per level

    # ---- PhysicsEnv ----------------------------------------------------------------------------------------------
    def _load(self, task_id: str) -> None:
        self.world = CutRopeWorld(self._levels[task_id])

    def _apply(self, action: CutRopeAction) -> StepOutcome:
        return self._step(action)

    def _idle(self) -> StepOutcome:
        return self._step(None)

    def _progress(self) -> float:
        return self.world.progress() if self.world is not None else 0.0

    def _render_raw(self) -> np.ndarray:
        return draw(self.world)

    def _render_annotated(self, raw: np.ndarray) -> np.ndarray:
        from icprl_envs_cutrope.render import annotate_world
        return annotate_world(self.world, raw)

    def _state_text(self) -> str:
        world = self.world
        state = world.state
        x, y = world.candy_position()
        holders = [f"Pin {i + 1}" for i in sorted(world.pin_ropes)]
        holders += [f"Active Pin {i + 1}" for i in sorted(world.active_ropes)]
        lines = [
            f"Time {state.time:.1f} s, action {self._steps} of {MAX_STEPS} used. Candy at ({x:.0f}, {y:.0f}) px, "
            f"Om Nom's mouth at ({world.level.om_nom.x:.0f}, {world.level.om_nom.y:.0f}) px (y grows downwards).",
            "Ropes holding the candy: " + (", ".join(holders) or "none") + ".",
        ]
        if state.bubble_holding is not None:
            lines.append(f"Bubble {state.bubble_holding + 1} holds the candy and lifts it.")
        if state.status != "running":
            lines.append(state.cause)
        return "\n".join(lines)

    @property
    def observation(self) -> Observation:
        """The base observation plus the attempt's first frame: the live image moves on from step to step."""
        obs = super().observation
        if obs.initial is None:
            obs = obs.model_copy(update={"initial": self._initial_frame()})
            self._observation = obs
        return obs

    # ---- this env ------------------------------------------------------------------------------------------------
    def _initial_frame(self) -> np.ndarray:
        """The raw screenshot of the level's start (a fresh world, so it holds after `restore` too)."""
        if self._initial is None or self._initial[0] != self.task_id:
            self._initial = (self.task_id, draw(CutRopeWorld(self._levels[self.task_id])))
        return self._initial[1]

    def _step(self, action: CutRopeAction | None) -> StepOutcome:
        """One step's window, rendering only the keyframes; those after an early end repeat the final state."""
        world = self.world
        frames = max(1, round(window_of(action) * FPS))
        wanted = keyframe_indices(frames) if self.record_keyframes else []
        shots: dict[int, np.ndarray] = {}

        def on_frame(frame: int) -> None:
            if frame in wanted:
                shots[frame] = draw(world)

        step_world(world, action, on_frame if wanted else None)
        final = draw(world) if any(i not in shots for i in wanted) else None
        state = world.state
        return StepOutcome(
            solved=state.status == "eaten",
            progress=world.progress(),
            terminated=state.status != "running",
            keyframes=[shots.get(i, final) for i in wanted],
            events=list(world.events),
            info={"time": round(state.time, 4), "status": state.status},
        )

    def _scene_view(self) -> SceneView | None:
        """The codec's view of the live world (None before the first reset)."""
        return scene_view(self.world) if self.world is not None else None
