"""The phyre env on PHYRE's official dev scenes: gymnasium contract, attempts, invalid balls, keyframes, rendering."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import icprl_core
from icprl_envs_phyre.phyre.env import PhyreEnv

REFERENCE = "/work/shared/reference/phyre/ball_tasks_dev.json.gz"


@pytest.fixture(scope="module")
def env():
    return PhyreEnv(task_file=REFERENCE)


def test_check_env_passes(env):
    check_env(env, skip_render_check=False)


def test_make_by_name_and_gym_id():
    env = icprl_core.make("phyre", task_file=REFERENCE, render_mode="rgb_array")
    assert env.protocol.horizon == "single" and env.protocol.max_attempts == 10
    assert env.protocol.default_strategy == "perturbation"
    gym_env = gymnasium.make("icprl_envs_phyre:icprl/PHYRE-v0", task_file=REFERENCE)
    assert gym_env.unwrapped.protocol.name == "phyre"


def test_a_reference_solution_solves_and_yields_five_keyframes(env):
    task_id = env.task_ids("test")[0]
    env.reset(options={"task_id": task_id})
    x, y, r = env.task.solutions[0]
    _, reward, terminated, _, info = env.step({"x": x, "y": y, "r": r})
    assert reward == 1.0 and terminated and info["solved"] and info["valid"]
    assert info["progress"] == 1.0
    assert len(info["keyframes"]) == 5 and info["keyframes"][0].shape == (256, 256, 3)
    assert not np.array_equal(info["keyframes"][0], info["keyframes"][-1])
    assert any("solved" in e for e in info["events"])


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


def test_larger_image_for_models():
    big = PhyreEnv(task_file=REFERENCE, image_size=512)
    obs, _ = big.reset(options={"task_id": "00000:000"})
    assert obs["image"].shape == (512, 512, 3) and big.observation_space["image"].shape == (512, 512, 3)


def test_unknown_task_split_and_fold_are_refused(env):
    with pytest.raises(KeyError):
        env.reset(options={"task_id": "99999:999"})
    with pytest.raises(ValueError, match="unknown split"):
        env.task_ids("nope")
    with pytest.raises(ValueError, match="fold"):
        PhyreEnv(task_file=REFERENCE, fold=9)


def test_snapshot_restore_reproduces_the_attempt(env):
    env.reset(options={"task_id": "00001:003"})
    snap = env.snapshot()
    _, _, _, _, first = env.step("Cell: 20, Radius: 5")
    env.restore(snap)
    _, _, _, _, again = env.step("Cell: 20, Radius: 5")
    assert first["solved"] == again["solved"] and first["simulation_steps"] == again["simulation_steps"]


def test_recorded_solutions_are_action_texts_that_solve():
    env = PhyreEnv()
    task_id = env.task_ids("train")[0]
    texts = env.solutions(task_id)
    assert texts and all(t.startswith("Cell: ") for t in texts)
    env.reset(options={"task_id": task_id})
    assert env.step(texts[0])[4]["solved"]
