"""One ball action on one task, end to end: PHYRE's mapper, occlusion test and the Box2D run, as one status.

The statuses are PHYRE's (`INVALID_INPUT`, `NOT_SOLVED`, `SOLVED`); solvers, the task-set builder, the env and the
benchmarks all go through `evaluate`, so they agree on what an action does.
"""

from __future__ import annotations

from dataclasses import dataclass

from icprl_envs_phyre.phyre.physics import CompiledScene, SimulationResult, simulate
from icprl_envs_phyre.phyre.scene import ActionRejected, OcclusionTest, Task, UserBall, ball_from_normalized


@dataclass
class Evaluation:
    valid: bool
    solved: bool
    error: str | None
    ball: UserBall | None
    result: SimulationResult | None


class TaskSimulator:
    """Simulates ball actions on one task; the scene's Box2D definitions and occlusion geometry are built once."""

    def __init__(self, task: Task) -> None:
        self.task = task
        self.compiled = CompiledScene(task.scene, task.goal)
        self.occlusion = OcclusionTest(task.scene)

    def place_ball(self, action: tuple[float, float, float]) -> UserBall:
        """The quantized ball of a normalized action, or `ActionRejected` saying why PHYRE would not simulate it."""
        ball = ball_from_normalized(*action)
        hit = self.occlusion.overlapping_body((ball.x, ball.y), ball.radius)
        if hit is not None:
            body = self.task.scene.bodies[hit]
            kind = "wall" if body.shape_type == "undefined" else body.shape_type
            raise ActionRejected(
                f"the ball at ({ball.x}, {ball.y}) px with radius {ball.radius} px overlaps the {body.color} {kind}"
            )
        return ball

    def is_valid(self, action: tuple[float, float, float]) -> bool:
        """Whether PHYRE would simulate this action at all (no simulation is run)."""
        try:
            self.place_ball(action)
        except ActionRejected:
            return False
        return True

    def evaluate(self, action: tuple[float, float, float] | None, record_poses: bool = False) -> Evaluation:
        """Simulate a normalized ball action (None: the scene without a ball)."""
        ball = None
        if action is not None:
            try:
                ball = self.place_ball(action)
            except ActionRejected as exc:
                return Evaluation(False, False, str(exc), None, None)
        result = simulate(self.compiled, ball, record_poses)
        return Evaluation(True, result.solved, None, ball, result)

