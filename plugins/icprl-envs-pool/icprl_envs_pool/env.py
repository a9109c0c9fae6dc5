"""`PoolEnv`: DeepPHY's 9-ball task as a gymnasium Env. One episode is the whole game; each step is one shot (an
attempt), and the table carries over between shots."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from icprl_core.env import PhysicsEnv, StepOutcome, keyframe_indices
from icprl_core.models import BenchmarkProtocol

from icprl_envs_pool.codec import PoolCodec, PoolShot
from icprl_envs_pool.physics import BallSystem, ShotResult, default_physics
from icprl_envs_pool.play import MAX_SHOTS, Shot, free_spot, take_shot
from icprl_envs_pool.prompts import fill, prompt_pieces
from icprl_envs_pool.rules import CUE, NINE, judge, lowest_ball
from icprl_envs_pool.tasks import PoolTask, default_tasks, read_task_file

RULES = ("deepphy", "legal")
POCKET_NAMES = {"lb": "bottom-left", "lc": "left side", "lt": "top-left", "rb": "bottom-right", "rc": "right side",
                "rt": "top-right"}


@dataclass(frozen=True)
class PoolSnapshot:
    """An exact copy of a game in progress (the balls' full state and the shot bookkeeping)."""

    task_id: str
    system: BallSystem
    shots: int
    done: bool
    pocketed: tuple[str, ...]
    actions: tuple[Any, ...]


class PoolEnv(PhysicsEnv):
    """9-ball after DeepPHY: 15 shots to pocket the 9; shots aimed automatically at the lowest-numbered ball."""

    protocol = BenchmarkProtocol(
        name="pooltool",
        max_attempts=MAX_SHOTS,
        max_steps_per_attempt=1,
        resets_between_attempts=False,
        default_strategy="lcb",
        prompts=prompt_pieces(MAX_SHOTS),
    )
    image_shape = (512, 272)
    default_split = "test"

    def __init__(self, render_mode: str | None = "rgb_array", record_keyframes: bool = True,
                 task_file: str | None = None, rules: str = "deepphy", strike_table: str = "deepphy") -> None:
        if rules not in RULES:
            raise ValueError(f"rules must be one of {RULES}, not {rules!r}")
        self.codec = PoolCodec(strike_table)
        super().__init__(render_mode=render_mode, record_keyframes=record_keyframes)
        self.rules = rules
        self.phys = default_physics()
        self._games = read_task_file(task_file) if task_file else default_tasks()
        self.tasks = self._games.index
        self.system: BallSystem | None = None
        self._pocketed: list[str] = []

    # ---- tasks ----------------------------------------------------------------------------------------------
    def task(self, task_id: str) -> PoolTask:
        """The task's starting table (and its recorded solution)."""
        self.tasks.check(task_id)
        return self._games.tasks[task_id]

    def _load(self, task_id: str) -> None:
        self.system = BallSystem(self.phys, dict(self._games.tasks[task_id].balls))
        self._pocketed = []

    # ---- one shot -------------------------------------------------------------------------------------------
    def _apply(self, action: PoolShot) -> StepOutcome:
        shot = take_shot(self.system, action, record=self.record_keyframes)
        result, pocketed = shot.result, shot.pocketed
        self._pocketed += [b for b in pocketed if b != CUE]
        break_shot = self._steps == 1 and len(shot.before) == 10  # a full rack: the first shot is the break
        verdict = judge(result, list(shot.before), break_shot)
        nine = NINE in pocketed
        solved = nine and (self.rules == "deepphy" or verdict.legal)
        info = {
            "shot": self._steps,
            "phi": shot.phi,
            "target": shot.target,
            "pocketed": [b for b in pocketed if b != CUE],
            "pockets": {b: p for b, p, _ in result.pocketed},
            "cue_scratch": CUE in pocketed,
            "cue_respotted": shot.respotted,
            "first_ball_hit": result.first_ball_hit(CUE),
            "legal": verdict.legal,
            "foul": verdict.reason or None,
            "nine_pocketed": nine,
            "win_deepphy": nine,
            "win_legal": nine and verdict.legal,
            "n_events": len(result.events),
        }
        outcome = StepOutcome(
            solved=solved,
            progress=self._progress(),
            # the 9 down ends the game (a loss under rules="legal" if the shot was a foul), as does an empty table
            terminated=nine or lowest_ball(self.system.positions()) is None,
            events=self._describe(result, shot.target, verdict),
            info=info,
        )
        if self.record_keyframes:
            outcome.keyframes = self._keyframes(shot)
        return outcome

    def _keyframes(self, shot: Shot) -> list[np.ndarray]:
        """The 5 frames uniformly spaced over the shot (drawn only for those 5 instants)."""
        from icprl_envs_pool.render import render_table
        frames = 60
        result = shot.result
        times = [result.duration * (k + 1) / frames for k in keyframe_indices(frames)]
        return [render_table(self.phys, result.positions_at(shot.start, t), self.image_shape) for t in times]

    def _describe(self, result: ShotResult, target: str | None, verdict) -> list[str]:
        events = []
        first = result.first_ball_hit(CUE)
        if first is None:
            events.append("The cue ball hit no ball.")
        else:
            events.append(f"The cue ball hit the {first} first" + ("." if first == target else f", not the {target}."))
        for ball, pocket, t in result.pocketed:
            name = "The cue ball" if ball == CUE else f"The {ball}"
            events.append(f"{name} fell into the {POCKET_NAMES.get(pocket, pocket)} pocket after {t:.1f} s.")
        if not result.pocketed:
            events.append("No ball was pocketed.")
        if not verdict.legal:
            events.append(f"Foul under 9-ball rules: {verdict.reason}")
        return events

    def _progress(self) -> float:
        if NINE in self._pocketed:
            return 1.0
        return len(self._pocketed) / 10.0

    # ---- observation ----------------------------------------------------------------------------------------
    def _balls_shown(self) -> dict[str, tuple[float, float]]:
        """The balls as the next shot will find them (a pocketed cue ball shown at its respot)."""
        balls = self.system.positions()
        if CUE not in balls:
            balls[CUE] = free_spot(self.phys, balls, self.phys.respot_xy)
        return balls

    def _render_raw(self) -> np.ndarray:
        from icprl_envs_pool.render import render_table
        return render_table(self.phys, self._balls_shown(), self.image_shape)

    def _render_annotated(self, raw: np.ndarray) -> np.ndarray:
        from icprl_envs_pool.render import render_table
        balls = self._balls_shown()
        target = lowest_ball(balls)
        return render_table(self.phys, balls, self.image_shape, labels=True, aim=(CUE, target) if target else None)

    def _state_text(self) -> str:
        balls = self._balls_shown()
        listed = ", ".join(f"{b} ({x:.3f}, {y:.3f})" for b, (x, y) in balls.items())
        return fill("state", shot=min(self._steps + 1, MAX_SHOTS), max_shots=MAX_SHOTS,
                    target=lowest_ball(balls) or "none", balls=listed, pocketed=", ".join(self._pocketed) or "none")

    # ---- exact snapshots ------------------------------------------------------------------------------------
    def snapshot(self) -> PoolSnapshot:
        return PoolSnapshot(self.task_id or "", self.system.copy(), self._steps, self._done, tuple(self._pocketed),
                            tuple(self._actions))

    def restore(self, snapshot: Any) -> None:
        if not isinstance(snapshot, PoolSnapshot):
            raise TypeError(f"not a snapshot of this env: {type(snapshot).__name__}")
        self.task_id = snapshot.task_id
        self.system = snapshot.system.copy()
        self._steps = snapshot.shots
        self._done = snapshot.done
        self._pocketed = list(snapshot.pocketed)
        self._actions = list(snapshot.actions)
        self._observation = None
