"""The phyre env on PHYRE's official dev scenes: gymnasium contract, attempts, invalid balls, keyframes, rendering,
the prompt a policy receives, and the errors a user sees."""

from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import icprl_core
from icprl_core.models import DecisionRequest
from icprl_core.prompting import vla_prompt
from icprl_core.tasks import UnknownSplit, UnknownTask
from icprl_envs_phyre.phyre.env import PhyreEnv

SCENES = Path(__file__).parent / "data" / "phyre" / "ball_tasks_first.json.gz"  # see data/phyre/README.md


@pytest.fixture(scope="module")
def env():
    return PhyreEnv(task_file=SCENES)


def test_check_env_passes(env):
    check_env(env, skip_render_check=False)


def test_make_by_name_and_gym_id():
    env = icprl_core.make("phyre", task_file=str(SCENES), render_mode="rgb_array")
    assert env.protocol.max_steps_per_attempt == 1 and env.protocol.max_attempts == 10
    assert env.protocol.default_strategy == "perturbation"
    gym_env = gymnasium.make("icprl_envs_phyre:icprl/PHYRE-v0", task_file=SCENES)
    assert gym_env.unwrapped.protocol.name == "phyre"
    assert gym_env.unwrapped.task_ids("test") == env.task_ids("test")


def test_a_reference_solution_solves_and_yields_five_keyframes(env):
    task_id = env.task_ids("test")[0]
    (text,) = env.solutions(task_id)[0]
    assert text.startswith('{"x": ')
    env.reset(options={"task_id": task_id})
    _, reward, terminated, _, info = env.step(text)
    assert reward == 1.0 and terminated and info["solved"] and info["valid"]
    assert info["progress"] == 1.0 and info["action_text"] == text
    assert len(info["keyframes"]) == 5 and info["keyframes"][0].shape == (256, 256, 3)
    assert not np.array_equal(info["keyframes"][0], info["keyframes"][-1])
    assert any("solved" in e for e in info["events"])


def test_a_ball_that_misses_is_valid_and_not_solved(env):
    env.reset(options={"task_id": "00000:000"})
    _, reward, terminated, _, info = env.step("Cell: 1, Radius: 1")
    assert info["valid"] and not info["solved"] and reward == 0.0 and terminated
    assert any("never touched" in e or "did not stay" in e for e in info["events"])


def test_an_overlapping_ball_is_invalid_and_uses_the_attempt(env):
    env.reset(options={"task_id": "00000:000"})
    green = env.task.scene.bodies[env.task.goal.body_a]
    x, y = green.position
    _, reward, terminated, _, info = env.step({"x": x / 255, "y": y / 255, "r": 0.1})
    assert reward == 0.0 and terminated
    assert not info["valid"] and "overlaps the green ball" in info["error"]


def test_unparseable_text_is_invalid_with_the_codec_error(env):
    env.reset(options={"task_id": "00000:000"})
    _, reward, terminated, _, info = env.step("Cell: 99, Radius: 2")
    assert not info["valid"] and "out of range" in info["error"] and terminated and reward == 0.0


def test_observation_grid_and_text(env):
    obs, _ = env.reset(options={"task_id": "00000:000"})
    assert obs["image"].shape == obs["annotated"].shape == (256, 256, 3)
    red = (obs["annotated"][..., 0] > 200) & (obs["annotated"][..., 1] < 60)
    assert red[:, 32].mean() > 0.5 and red[32, :].mean() > 0.5  # grid lines at every 32 px
    assert "green ball" in obs["text"] and "Goal:" in obs["text"]


def test_the_policy_prompt_holds_the_action_format_and_the_scene(env):
    env.reset(options={"task_id": "00000:000"})
    request = DecisionRequest(env="phyre", task_id="00000:000", protocol=env.protocol, observation=env.observation,
                              attempt=2, seed=0, codec=env.codec)  # fmt: skip
    prompt = vla_prompt(request).text
    assert env.protocol.prompts.action_format == env.codec.instructions
    assert "Answer in exactly this format:\nCell: N, Radius: R" in prompt
    assert "Task 00000:000. Goal: Make sure the green ball is touching the blue ball." in prompt
    assert "attempt 2 of 10" in prompt and "$" not in prompt


def test_larger_image_for_models():
    big = PhyreEnv(task_file=SCENES, image_size=512)
    obs, _ = big.reset(options={"task_id": "00000:000"})
    assert obs["image"].shape == (512, 512, 3) and big.observation_space["image"].shape == (512, 512, 3)


def test_unknown_task_split_and_fold_are_refused_in_one_line(env):
    with pytest.raises(UnknownTask, match="phyre has no task '99999:999'") as task:
        env.reset(options={"task_id": "99999:999"})
    assert "\n" not in str(task.value)
    with pytest.raises(UnknownSplit) as split:
        env.task_ids("nope")
    assert str(split.value) == "phyre has no split 'nope'; its splits: train, test, within-test, cross-test, all"
    with pytest.raises(UnknownSplit, match="'nope'"):
        PhyreEnv(task_file=SCENES, split="nope")
    with pytest.raises(ValueError, match="fold must be in 0..4, got 9"):
        PhyreEnv(task_file=SCENES, fold=9)


def test_snapshot_restore_reproduces_the_attempt(env):
    env.reset(options={"task_id": "00001:000"})
    snap = env.snapshot()
    _, _, _, _, first = env.step("Cell: 20, Radius: 5")
    env.restore(snap)
    _, _, _, _, again = env.step("Cell: 20, Radius: 5")
    assert first["valid"] and first["simulation_steps"] > 0
    assert first["solved"] == again["solved"] and first["simulation_steps"] == again["simulation_steps"]


def test_recorded_solutions_are_one_text_plays_that_solve():
    env = PhyreEnv()
    task_id = env.task_ids("train")[0]
    plays = env.solutions(task_id)
    env.reset(options={"task_id": task_id})
    cell, radius = env.task.solving_actions[0]
    assert plays[0] == (f"Cell: {cell}, Radius: {radius}",) and all(len(p) == 1 for p in plays)
    assert env.step(plays[0][0])[4]["solved"]
    with pytest.raises(UnknownTask):
        env.solutions("99999:999")


def test_envs_built_alike_share_one_task_index():
    assert PhyreEnv().tasks is PhyreEnv(split="train").tasks
    other_fold = PhyreEnv(fold=1).tasks
    assert other_fold is not PhyreEnv().tasks
    assert other_fold.ids("all") == PhyreEnv().tasks.ids("all") and other_fold.ids("test") != PhyreEnv().task_ids()
    assert PhyreEnv(task_file=SCENES).tasks is PhyreEnv(task_file=str(SCENES)).tasks
