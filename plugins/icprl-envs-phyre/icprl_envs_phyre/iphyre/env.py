"""`IPhyreEnv`: I-PHYRE as a benchmark environment. One gymnasium episode is one attempt, and its one step is the
whole timed plan: the world then runs for up to 15 s (DeepPHY's protocol, 10 attempts per game)."""

from __future__ import annotations

from functools import cache

import numpy as np

from icprl_core.env import PhysicsEnv, StepOutcome, keyframe_indices
from icprl_core.models import Action, BenchmarkProtocol
from icprl_envs_phyre.iphyre.codec import IPhyreCodec, IPhyrePlan
from icprl_envs_phyre.iphyre.game import Game
from icprl_envs_phyre.iphyre.physics import MAX_TIME, SCREEN, Pose, Rollout, initial_pose, run_plan
from icprl_envs_phyre.iphyre.prompts import prompt_pieces
from icprl_envs_phyre.iphyre.tasks import ENV_NAME, GameSet, load_iphyre_package, load_own, load_task_file

DEFAULT_FPS = 10  # DeepPHY's IPHYRE(game, fps=10); 60 is the original's default
MAX_FPS = 240
TASK_SETS = {"own": load_own, "iphyre": load_iphyre_package}


@cache
def game_protocol(action_format: str) -> BenchmarkProtocol:
    """DeepPHY's protocol (10 attempts of one timed plan each) with prompts whose action format is a game's codec
    instructions, which name its gray blocks: one per block count, shared by the games that have it."""
    return BenchmarkProtocol(
        name=ENV_NAME,
        max_attempts=10,
        max_steps_per_attempt=1,
        resets_between_attempts=True,
        default_strategy="perturbation",
        prompts=prompt_pieces(MAX_TIME, action_format),
    )


class IPhyreEnv(PhysicsEnv):
    """I-PHYRE games: eliminate gray blocks at chosen times so that every red ball falls out of the bottom.

    Options: `task_set` "own" (the project's 40 games, default) or "iphyre" (the installed package's official games),
    or `task_file` (a JSON file in the reference schema, the own schema or a `PARAS`-like mapping); `fps` the frame
    rate, which changes the physics itself (one step per frame).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": DEFAULT_FPS}
    image_shape = (600, 600)
    default_split = "test"

    def __init__(
        self,
        *,
        task_set: str = "own",
        task_file: str | None = None,
        fps: int = DEFAULT_FPS,
        render_mode: str | None = "rgb_array",
        record_keyframes: bool = True,
    ) -> None:
        super().__init__(render_mode=render_mode, record_keyframes=record_keyframes)
        if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= MAX_FPS:
            raise ValueError(f"fps must be an integer from 1 to {MAX_FPS}, not {fps!r}")
        if task_file is not None:
            self.games: GameSet = load_task_file(task_file)
        elif task_set in TASK_SETS:
            self.games = TASK_SETS[task_set]()
        else:
            raise ValueError(f"task_set must be one of {sorted(TASK_SETS)} (or give task_file), not {task_set!r}")
        self.fps = fps
        self.metadata = {**self.metadata, "render_fps": fps}
        self.tasks = self.games.task_index(fps)
        self._set_game(self.games.games[0])

    def _set_game(self, game: Game) -> None:
        """Make `game` current: its world in the initial state, its codec, and its protocol, whose prompts name its
        gray blocks (the runner reads `protocol` after each reset)."""
        self.game = game
        self.codec = IPhyreCodec(len(game.params.eliminable_blocks))
        self.protocol = game_protocol(self.codec.instructions)
        self._pose: Pose = initial_pose(game.params)
        self._caption = "t = 0.0 s"

    # ---- PhysicsEnv ---------------------------------------------------------------------------------------------
    def _load(self, task_id: str) -> None:
        self._set_game(self.games.game(task_id))

    def _apply(self, action: Action) -> StepOutcome:
        action = self.codec.parse(self.codec.format(action))  # an Action given directly is checked like text
        rollout = run_plan(self.game.params, action.clicks, self.fps, record_poses=self.record_keyframes)
        self._pose = rollout.final
        self._caption = f"t = {rollout.steps / self.fps:.1f} s"
        keyframes = []
        if self.record_keyframes:
            from icprl_envs_phyre.iphyre.render import render_annotated, render_scene

            first = rollout.steps - len(rollout.poses)  # steps done before the first recorded pose
            for k in keyframe_indices(len(rollout.poses)):
                pose = rollout.poses[k]
                scene = render_scene(self.game.params, pose)
                caption = f"t = {(first + k + 1) / self.fps:.1f} s"
                keyframes.append(render_annotated(self.game.params, pose, scene, caption))
        return StepOutcome(
            solved=rollout.solved,
            progress=rollout.balls_out / len(self.game.params.ball),
            terminated=True,
            keyframes=keyframes,
            events=self._events(action, rollout),
            info={
                "solved_time": rollout.solved_time,
                "steps_simulated": rollout.steps,
                "click_steps": rollout.click_steps,
                "eliminated": rollout.eliminated,
                "balls_out": rollout.balls_out,
                "fps": self.fps,
            },
        )

    def _events(self, plan: IPhyrePlan, rollout: Rollout) -> list[str]:
        events = []
        for click, step, removed in zip(plan.clicks, rollout.click_steps, rollout.eliminated):
            what = "eliminated" if removed else "clicked, but nothing was removed"
            events.append(f"At {step / self.fps:.1f} s gray block {click.index} was {what}.")
        for click in plan.clicks[len(rollout.eliminated) :]:
            events.append(f"The click on gray block {click.index} at {click.time:.2f} s never ran (the game was over).")
        for k, step in enumerate(rollout.ball_out_steps):
            if step is not None:
                events.append(f"Red ball {k} fell out of the bottom at {step / self.fps:.1f} s.")
        n = len(self.game.params.ball)
        if rollout.solved:
            events.append(f"Solved at {rollout.solved_time:.1f} s: every red ball is out.")
        else:
            left = n - rollout.balls_out
            events.append(f"Time is up at {MAX_TIME:g} s: {left} of {n} red balls are still in the scene.")
        return events

    def _progress(self) -> float:
        nb = len(self.game.params.block)
        balls = self._pose.positions[nb:]
        return sum(1 for _, y in balls if y > SCREEN) / len(balls)

    def _render_raw(self) -> np.ndarray:
        from icprl_envs_phyre.iphyre.render import render_scene
        return render_scene(self.game.params, self._pose)

    def _render_annotated(self, raw: np.ndarray) -> np.ndarray:
        from icprl_envs_phyre.iphyre.render import render_annotated
        return render_annotated(self.game.params, self._pose, raw, self._caption)

    def _state_text(self) -> str:
        params = self.game.params
        lines = [f"Game {self.game.name} ({self.game.group}), {self.fps} fps, time limit {MAX_TIME:g} s."]
        for index, block in enumerate(params.eliminable_blocks):
            if self._pose.present[block]:
                (x1, y1), (x2, y2) = params.block[block]
                lines.append(f"Gray block {index}: from ({x1:.0f}, {y1:.0f}) to ({x2:.0f}, {y2:.0f}).")
        nb = len(params.block)
        for k, (_, _, r) in enumerate(params.ball):
            x, y = self._pose.positions[nb + k]
            lines.append(f"Red ball {k}: centre ({x:.0f}, {y:.0f}), radius {r:.0f}.")
        return "\n".join(lines)
