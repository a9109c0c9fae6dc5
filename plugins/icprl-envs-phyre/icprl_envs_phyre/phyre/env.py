"""`PhyreEnv`: the PHYRE-style environment (SPEC §6). One gymnasium episode is one attempt: place one red ball.

Tasks come from the project's generated set (package data) or, with `task_file=`, from any file in the reference
schema (`ball_tasks_dev.json.gz`: PHYRE's official scenes). Splits and solving plays come from `tasks.task_set`
(`fold` selects the fold).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from icprl_core.env import PhysicsEnv, StepOutcome, keyframe_indices
from icprl_core.models import Action, BenchmarkProtocol
from icprl_core.protocols import InvalidAction

from icprl_envs_phyre.phyre.codec import GRID, BallAction, CellAction, PhyreCodec
from icprl_envs_phyre.phyre.physics import SUCCESS_STEPS, TIME_STEP
from icprl_envs_phyre.phyre.prompts import prompt_pieces
from icprl_envs_phyre.phyre.scene import SCENE_SIZE, Task
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import task_set

MAX_ATTEMPTS = 10


class PhyreEnv(PhysicsEnv):
    """PHYRE's ball tier on Box2D: 10 attempts per task, each one ball placed before the world runs."""

    default_split = "test"

    def __init__(
        self,
        render_mode: str | None = "rgb_array",
        record_keyframes: bool = True,
        task_file: str | Path | None = None,
        split: str = "test",
        fold: int = 0,
        image_size: int = SCENE_SIZE,
    ) -> None:
        image_size = int(image_size)
        if not 64 <= image_size <= 2048:
            raise ValueError(f"image_size must be in 64..2048, got {image_size}")
        self.image_shape = (image_size, image_size)
        super().__init__(render_mode=render_mode, record_keyframes=record_keyframes)
        self.protocol = BenchmarkProtocol(
            name="phyre",
            max_attempts=MAX_ATTEMPTS,
            default_strategy="perturbation",
            prompts=prompt_pieces(),
        )
        self.codec = PhyreCodec(self.protocol.prompts.action_format)
        self.fold = int(fold)
        self.tasks, self._by_id = task_set(task_file or None, self.fold)
        self.tasks.ids(split)  # refuses an unknown split now rather than at the first reset
        self.default_split = split
        self._simulators: dict[str, TaskSimulator] = {}
        self.task: Task | None = None

    # ---- PhysicsEnv ----------------------------------------------------------------------------------------------
    def simulator(self, task_id: str) -> TaskSimulator:
        """The (cached) simulator of a task, for solvers and oracles."""
        if task_id not in self._simulators:
            self._simulators[task_id] = TaskSimulator(self._by_id[task_id])
        return self._simulators[task_id]

    def _load(self, task_id: str) -> None:
        self.task = self._by_id[task_id]

    def _apply(self, action: Action) -> StepOutcome:
        if not isinstance(action, (CellAction, BallAction)):
            raise TypeError(f"not a phyre action: {type(action).__name__}")
        evaluation = self.simulator(self.task.task_id).evaluate(action.normalized(), record_poses=self.record_keyframes)
        if not evaluation.valid:  # well-formed, but PHYRE would not simulate it: an invalid action
            raise InvalidAction(evaluation.error)
        result, ball = evaluation.result, evaluation.ball
        events = [f"A red ball of radius {ball.radius} px was placed at ({ball.x}, {ball.y}) px."]
        if result.first_touch_step is None:
            events.append("The green object never touched the goal object.")
        else:
            seconds = result.first_touch_step * TIME_STEP
            events.append(f"The green object first touched the goal object after {seconds:.2f} s.")
        if result.solved:
            events.append(f"They stayed in contact for {SUCCESS_STEPS * TIME_STEP:.0f} s: the task is solved.")
        elif result.first_touch_step is not None:
            events.append(f"They did not stay in contact for {SUCCESS_STEPS * TIME_STEP:.0f} s.")
        if result.all_asleep_step is not None and not result.solved:
            events.append(f"Everything came to rest after {result.all_asleep_step * TIME_STEP:.2f} s.")
        keyframes = []
        if self.record_keyframes and result.poses:
            from icprl_envs_phyre.phyre.render import render_scene

            size = self.image_shape[0]
            keyframes = [
                render_scene(self.task.scene, size, result.poses[i], ball) for i in keyframe_indices(len(result.poses))
            ]
        info = {"simulation_steps": result.steps, "ball": {"x": ball.x, "y": ball.y, "radius": ball.radius}}
        return StepOutcome(
            solved=result.solved, progress=float(result.solved), keyframes=keyframes, events=events, info=info
        )

    def _render_raw(self) -> np.ndarray:
        """The task's initial scene: every attempt starts from it (the keyframes show what an action did)."""
        from icprl_envs_phyre.phyre.render import render_scene
        return render_scene(self.task.scene, self.image_shape[0])

    def _render_annotated(self, raw: np.ndarray) -> np.ndarray:
        from icprl_envs_phyre.phyre.render import annotate_grid
        return annotate_grid(raw)

    def _state_text(self) -> str:
        task = self.task
        lines = [f"Task {task.task_id}. Goal: {task.description or 'make the green object touch the goal object.'}"]
        for index, body in enumerate(task.scene.bodies):
            if body.shape_type == "undefined" and body.color == "black" and index < 4:
                continue  # the four walls around the canvas
            x, y = body.position
            role = " (goal)" if index in (task.goal.body_a, task.goal.body_b) else ""
            motion = "dynamic" if body.dynamic else "static"
            where = f"at ({x:.0f}, {y:.0f}) px, in cell {_cell_of(x, y)}"
            lines.append(f"- {body.color} {body.shape_type} ({motion}){role} {where}")
        return "\n".join(lines)


def _cell_of(x: float, y: float) -> int:
    col = min(GRID - 1, max(0, int(x / SCENE_SIZE * GRID)))
    row = min(GRID - 1, max(0, int((SCENE_SIZE - y) / SCENE_SIZE * GRID)))
    return row * GRID + col + 1
