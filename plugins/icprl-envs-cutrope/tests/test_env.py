"""CutRopeEnv: gymnasium's checker, DeepPHY's protocol, observations, snapshots and the shipped task set."""

from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import icprl_core
from icprl_core.models import DecisionRequest
from icprl_core.prompting import vla_prompt
from icprl_envs_cutrope import GYM_ID
from icprl_envs_cutrope.env import CutRopeEnv
from icprl_envs_cutrope.play import WINDOW

DEMO = Path(__file__).parent / "data" / "demo_level.json"


@pytest.fixture
def demo():
    env = CutRopeEnv(task_file=DEMO)
    env.reset(options={"task_id": "demo-01"})
    return env


def test_gymnasium_checker_passes():
    check_env(gymnasium.make(GYM_ID, record_keyframes=False).unwrapped, skip_render_check=False)


def test_made_by_name_and_by_gym_id():
    assert isinstance(icprl_core.make("cutrope"), CutRopeEnv)
    env = gymnasium.make(GYM_ID)
    assert isinstance(env.unwrapped, CutRopeEnv)
    assert env.unwrapped.protocol.max_steps_per_attempt == 10 and env.unwrapped.protocol.max_attempts == 1
    assert env.unwrapped.protocol.default_strategy == "lcb"


def test_observation_has_raw_annotated_and_text(demo):
    obs = demo.observation
    assert obs.image.shape == (480, 320, 3) and obs.annotated.shape == (480, 320, 3)
    assert not np.array_equal(obs.image, obs.annotated)  # the ids are drawn
    assert "Ropes holding the candy: Pin 1, Pin 2." in obs.text
    for piece in ("$state", "$history", "$action"):
        assert piece in demo.protocol.prompts.vla_template + demo.protocol.prompts.wm_template


def test_every_observation_carries_the_attempts_first_frame(demo):
    start = demo.observation
    assert start.initial is not None and np.array_equal(start.initial, start.image)
    demo.step("[cut_pin(id=1)]")
    after = demo.observation
    assert np.array_equal(after.initial, start.image) and not np.array_equal(after.image, start.image)
    snap = demo.snapshot()
    demo.reset(options={"task_id": "demo-01"})
    demo.restore(snap)
    assert np.array_equal(demo.observation.initial, start.image)
    prompt = vla_prompt(DecisionRequest(
        env="cutrope", task_id="demo-01", protocol=demo.protocol, observation=demo.observation, attempt=1, seed=0))
    assert prompt.images[0].label == "the scene at the start of this attempt"


def test_a_valid_step_runs_the_window_and_gives_five_keyframes(demo):
    _, reward, terminated, truncated, info = demo.step("[cut_pin(id=1)]")
    assert info["valid"] and info["error"] is None and reward == 0.0 and not (terminated or truncated)
    assert info["time"] == pytest.approx(WINDOW)
    assert info["events"] == ["The rope of Pin 1 was cut."]
    assert len(info["keyframes"]) == 5 and info["keyframes"][0].shape == (480, 320, 3)
    assert not np.array_equal(info["keyframes"][0], info["keyframes"][-1])


def test_an_invalid_action_uses_the_step_and_the_world_runs_on(demo):
    _, _, _, _, info = demo.step("[cut_pin(id=9)]")
    assert not info["valid"] and "no Pin 9" in info["error"]
    assert info["time"] == pytest.approx(WINDOW)
    _, _, _, _, info = demo.step("[cut_active_pin(id=1)]")
    assert not info["valid"] and "has no rope yet" in info["error"]
    _, _, _, _, info = demo.step({"name": "sleep", "seconds": 0.5})
    assert info["valid"] and info["time"] == pytest.approx(2 * WINDOW + 0.5)


def test_the_attempt_ends_after_ten_actions(demo):
    for k in range(10):
        _, _, terminated, truncated, _ = demo.step("[sleep(seconds=0.1)]")
        assert not terminated
        assert truncated == (k == 9)


def test_losing_the_candy_ends_the_attempt(demo):
    demo.step("[cut_pin(id=1)]")
    _, reward, terminated, _, info = demo.step("[cut_pin(id=2)]")
    assert terminated and reward == 0.0 and info["status"] == "lost"
    assert info["events"][-1] == demo.world.state.cause == "The candy left the screen."


def test_snapshot_and_restore_are_exact(demo):
    demo.step("[cut_pin(id=1)]")
    snap = demo.snapshot()
    before = demo.world.candy_position()
    demo.step("[cut_pin(id=2)]")
    demo.restore(snap)
    assert demo.world.candy_position() == before
    _, _, _, _, info = demo.step("[cut_pin(id=2)]")
    other = CutRopeEnv(task_file=DEMO)
    other.reset(options={"task_id": "demo-01"})
    other.step("[cut_pin(id=1)]")
    other.step("[cut_pin(id=2)]")
    assert other.world.candy_position() == demo.world.candy_position()


def test_shipped_task_set_has_88_levels_in_round_robin_box_order():
    env = CutRopeEnv()
    ids = env.task_ids("test")
    assert len(ids) == len(set(ids)) == 88
    assert [i.split("-")[0] for i in ids[:5]] == ["box1", "box2", "box3", "box4", "box5"]
    assert ids[0] == "box1-01" and "box2-07" in ids
    with pytest.raises(KeyError):
        env.task_ids("train")
    with pytest.raises(KeyError):
        env.reset(options={"task_id": "box9-99"})


def test_every_recorded_solution_solves_its_level():
    env = CutRopeEnv(record_keyframes=False)
    assert set(env.solutions) == set(env.task_ids())
    for task_id, actions in env.solutions.items():
        env.reset(options={"task_id": task_id})
        solved = False
        for text in actions:
            _, reward, terminated, truncated, info = env.step(text)
            assert info["valid"], (task_id, text, info["error"])
            solved = info["solved"]
            if terminated or truncated:
                break
        assert solved, task_id
        assert reward == 1.0


def test_waiting_alone_solves_none_of_the_first_levels():
    """All 88 are checked by benchmarks/cutrope_levels.py; here the first two of each box, the longest wait there is."""
    env = CutRopeEnv(record_keyframes=False)
    for task_id in env.task_ids()[:10]:
        env.reset(options={"task_id": task_id})
        for _ in range(10):
            _, reward, terminated, _, _ = env.step("[sleep(seconds=5)]")
            assert reward == 0.0
            if terminated:
                break
