"""CutRopeEnv: gymnasium's checker, DeepPHY's protocol, observations, snapshots and the shipped task set."""

import hashlib
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import icprl_core
from icprl_core.models import DecisionRequest
from icprl_core.prompting import vla_prompt
from icprl_core.tasks import UnknownSplit, UnknownTask
from icprl_envs_cutrope import GYM_ID
from icprl_envs_cutrope.env import CutRopeEnv
from icprl_envs_cutrope.levels import TaskSet
from icprl_envs_cutrope.play import WINDOW
from icprl_envs_cutrope.tasks import read_task_set

DEMO = Path(__file__).parent / "data" / "demo_level.json"
PUBLISHED_TEST_SHA256 = "e4b7a372bbe3d452d3031ce94233b90766fb7fba2c216dbbffe6bb16712a5dc1"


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


def test_shipped_test_split_has_88_levels_in_round_robin_box_order():
    env = CutRopeEnv()
    ids = env.task_ids("test")
    assert len(ids) == len(set(ids)) == 88
    assert [i.split("-")[0] for i in ids[:5]] == ["box1", "box2", "box3", "box4", "box5"]
    assert ids[0] == "box1-01" and "box2-07" in ids
    assert env.tasks.splits == ("test", "train")
    with pytest.raises(UnknownSplit, match="cutrope has no split 'validation'; its splits: test, train"):
        env.task_ids("validation")
    with pytest.raises(UnknownTask, match="cutrope has no task 'box9-99'"):
        env.reset(options={"task_id": "box9-99"})


def test_the_test_split_is_the_published_one():
    """The 88 levels and their solutions, byte for byte as published (the JSON of the file before the train split
    came, sha256 e4b7a372...): figures measured on them stay comparable."""
    shipped = read_task_set()
    test_ids = {level.id for level in shipped.levels}
    published = TaskSet(levels=shipped.levels, solutions=[s for s in shipped.solutions if s.level_id in test_ids])
    digest = hashlib.sha256(published.model_dump_json(exclude={"train_levels"}).encode()).hexdigest()
    assert digest == PUBLISHED_TEST_SHA256


def test_the_train_split_is_generated_apart_from_the_test_levels():
    env = CutRopeEnv()
    shipped = read_task_set()
    train = env.task_ids("train")
    assert len(train) == len(set(train)) >= 24
    assert not set(train) & set(env.task_ids("test"))
    assert train[:5] == ["train1-01", "train2-01", "train3-01", "train4-01", "train5-01"]  # families round robin
    layouts = {level.model_dump_json(exclude={"id", "box"}) for level in shipped.levels}
    assert not layouts & {level.model_dump_json(exclude={"id", "box"}) for level in shipped.train_levels}


def test_every_level_of_both_splits_has_a_recorded_play_that_solves_it():
    env = CutRopeEnv(record_keyframes=False)
    for task_id in env.task_ids("test") + env.task_ids("train"):
        plays = env.solutions(task_id)
        assert len(plays) == 1, task_id
        env.reset(options={"task_id": task_id})
        solved = False
        for text in plays[0]:
            assert env.codec.format(env.codec.parse(text)) == text
            _, reward, terminated, truncated, info = env.step(text)
            assert info["valid"], (task_id, text, info["error"])
            solved = info["solved"]
            if terminated or truncated:
                break
        assert solved and reward == 1.0, task_id


def test_waiting_alone_solves_none_of_the_first_levels():
    """All 88 are checked by benchmarks/cutrope_levels.py; here the first two of each box and of each train family,
    the longest wait there is."""
    env = CutRopeEnv(record_keyframes=False)
    for task_id in env.task_ids("test")[:10] + env.task_ids("train")[:10]:
        env.reset(options={"task_id": task_id})
        for _ in range(10):
            _, reward, terminated, _, _ = env.step("[sleep(seconds=5)]")
            assert reward == 0.0
            if terminated:
                break
