"""The Box2D simulator against PHYRE's own results on its official dev scenes, and PHYRE's action rules."""

import gzip
import json
from pathlib import Path

import pytest

from icprl_envs_phyre.phyre import physics
from icprl_envs_phyre.phyre.objects import ball, bar, walls
from icprl_envs_phyre.phyre.scene import ActionRejected, Goal, SceneSpec, Task, ball_from_normalized
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import parse_tasks

SCENES = Path(__file__).parent / "data" / "phyre" / "ball_tasks_first.json.gz"  # see data/phyre/README.md


@pytest.fixture(scope="module")
def reference():
    raw = json.load(gzip.open(SCENES, "rt"))
    return [(item, task) for item, task in zip(raw, parse_tasks(raw))]


def test_phyre_stable_solutions_solve_and_the_empty_scene_does_not(reference):
    # The first stable solution of the first dev task of every template (benchmarks/phyre_fidelity.py: all of them).
    assert sorted({task.template for _, task in reference}) == [f"{i:05d}" for i in range(25)]
    solved = 0
    for item, task in reference:
        simulator = TaskSimulator(task)
        assert not simulator.evaluate(None).solved, task.task_id
        solved += simulator.evaluate(tuple(item["reference"]["stable_solutions"][0])).solved
    assert solved >= 24  # 99.7% of all stable dev solutions solve; allow one miss among these 25


def test_action_mapper_follows_phyre():
    assert ball_from_normalized(0.5, 0.5, 0.5).model_dump() == {"x": 127, "y": 127, "radius": 17}
    assert ball_from_normalized(0.5, 0.5, 0.25).radius == 10  # round(9.5) -> 10: banker's rounding as Python's
    with pytest.raises(ActionRejected, match="outside"):
        ball_from_normalized(1.2, 0.5, 0.5)
    with pytest.raises(ActionRejected, match="does not fit"):
        ball_from_normalized(0.0, 0.5, 0.5)


def _two_ball_task(gap: float) -> Task:
    bodies = walls() + [ball(100, 10, 20, "green"), ball(120 + gap, 10, 20, "blue")]
    return Task(task_id="99999:000", template="99999", goal=Goal(body_a=4, body_b=5), scene=SceneSpec(bodies=bodies))


def test_overlap_is_invalid_but_touching_is_allowed():
    simulator = TaskSimulator(_two_ball_task(60.0))
    # green ball: centre (100, 10), radius 10. A ball of radius 10 centred 20 px away touches it: allowed.
    assert simulator.is_valid(((100 + 0) / 255, 40 / 255, (10 - 2) / 30))
    outcome = simulator.evaluate((100 / 255, 25 / 255, (10 - 2) / 30))
    assert not outcome.valid and "overlaps the green ball" in outcome.error
    assert not simulator.evaluate((100 / 255, 2 / 255, 0.0)).valid  # inside the bottom wall's reach


def test_two_goal_balls_touch_within_phyre_threshold():
    resting_apart = TaskSimulator(_two_ball_task(0.05)).evaluate(None)  # 0.05 px apart: counts as touching
    assert resting_apart.solved and resting_apart.result.all_asleep_step is not None
    assert not TaskSimulator(_two_ball_task(0.5)).evaluate(None).solved


def test_run_stops_early_when_everything_sleeps():
    outcome = TaskSimulator(_two_ball_task(40.0)).evaluate(None)
    assert not outcome.solved and outcome.result.steps < physics.MAX_STEPS
    assert outcome.result.all_asleep_step == outcome.result.steps


def test_touching_contact_of_a_ball_resting_on_a_bar_counts():
    bodies = walls() + [bar(128, 50, 100, 0, "purple"), ball(128, 50 + 2.56 + 8, 16, "green")]
    task = Task(task_id="99999:001", template="99999", goal=Goal(body_a=5, body_b=4), scene=SceneSpec(bodies=bodies))
    assert TaskSimulator(task).evaluate(None).solved
    task_far = task.model_copy(update={"goal": Goal(body_a=5, body_b=0)})  # the bottom wall is never touched
    assert not TaskSimulator(task_far).evaluate(None).solved
