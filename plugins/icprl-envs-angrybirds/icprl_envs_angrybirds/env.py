"""`AngryBirdsEnv`: DeepPHY's Angry Birds protocol on the headless simulator — one attempt, one shot per step, as many
steps as the level has birds; solved when every pig is gone; progress is the share of pigs destroyed.

Plays the project's levels (package data: 34 `test`, generated `train`), or a user's `task_file` (Science Birds /
Phy-Q level files, or a task set in the package's JSON format; see `tasks`).
"""

from __future__ import annotations

import numpy as np

from icprl_core.env import PhysicsEnv, StepOutcome, keyframe_indices
from icprl_core.models import BenchmarkProtocol

from icprl_envs_angrybirds.codec import AngryBirdsCodec, Shot
from icprl_envs_angrybirds.levels import Level
from icprl_envs_angrybirds.physics import ShotReport, World
from icprl_envs_angrybirds.prompts import prompt_pieces
from icprl_envs_angrybirds.tasks import TaskFile, packaged_tasks, read_task_file

IMAGE_SHAPE = (352, 560)  # (h, w): a 17.5-unit-wide level at 32 px per unit


def _protocol(max_birds: int) -> BenchmarkProtocol:
    return BenchmarkProtocol(
        name="angrybirds",
        max_attempts=1,
        max_steps_per_attempt=max_birds,
        resets_between_attempts=True,
        default_strategy="perturbation",
        prompts=prompt_pieces(max_birds),
    )


class AngryBirdsEnv(PhysicsEnv):
    """The Angry-Birds-style environment. `protocol.max_steps_per_attempt` is the loaded level's number of birds
    (before the first reset, the most birds of any level in the task set)."""

    codec = AngryBirdsCodec()
    image_shape = IMAGE_SHAPE
    default_split = "test"

    def __init__(self, task_file: TaskFile | None = None, life_quirk: bool = False,
                 render_mode: str | None = "rgb_array", record_keyframes: bool = True) -> None:
        if not isinstance(life_quirk, bool):
            raise ValueError(f"life_quirk must be true or false, not {life_quirk!r}")
        data = packaged_tasks() if task_file is None else read_task_file(task_file)
        self._levels: dict[str, Level] = dict(data.levels)
        self.tasks = data.index()
        self.protocol = _protocol(max(len(level.birds) for level in self._levels.values()))
        self.life_quirk = life_quirk
        self.world: World | None = None
        super().__init__(render_mode=render_mode, record_keyframes=record_keyframes)

    def level(self, task_id: str) -> Level:
        return self._levels[task_id]

    def _load(self, task_id: str) -> None:
        level = self._levels[task_id]
        self.world = World(level, life_quirk=self.life_quirk)
        if self.protocol.max_steps_per_attempt != len(level.birds):
            self.protocol = _protocol(len(level.birds))

    def _outcome(self, report: ShotReport) -> StepOutcome:
        world = self.world
        keyframes = []
        if self.record_keyframes and report.poses:
            from icprl_envs_angrybirds.render import render_world

            keyframes = [render_world(world, self.image_shape, report.poses[i])
                         for i in keyframe_indices(len(report.poses))]
        events = list(report.events)
        events.append(f"{world.pigs_left} of {world.pigs_total} pigs left; {len(world.birds_left)} birds left.")
        return StepOutcome(
            solved=world.solved,
            progress=world.progress(),
            terminated=world.solved or not world.birds_left,
            keyframes=keyframes,
            events=events,
            info={"pigs_left": world.pigs_left, "birds_left": list(world.birds_left), "sim_steps": report.steps},
        )

    def _apply(self, action: Shot) -> StepOutcome:
        return self._outcome(self.world.shoot(action.angle, action.power, record_poses=self.record_keyframes))

    def _idle(self) -> StepOutcome:
        return self._outcome(self.world.idle(record_poses=self.record_keyframes))

    def _progress(self) -> float:
        return self.world.progress() if self.world else 0.0

    def _render_raw(self) -> np.ndarray:
        from icprl_envs_angrybirds.render import render_world
        return render_world(self.world, self.image_shape)

    def _render_annotated(self, raw: np.ndarray) -> np.ndarray:
        from icprl_envs_angrybirds.render import annotate_world
        return annotate_world(self.world, raw)

    def _state_text(self) -> str:
        world = self.world
        queue = [kind[4:] for kind in world.birds_left]
        pigs = ", ".join(t.label for t in world.alive("pig")) or "none"
        current = queue[0] if queue else "none (no birds left)"
        after = ", ".join(queue[1:]) or "none"
        return (f"Level {self.task_id}. Bird on the slingshot: {current}. Birds after it: {after}. "
                f"Pigs left: {world.pigs_left} of {world.pigs_total} ({pigs}). Shots taken: {world.shots}.")
