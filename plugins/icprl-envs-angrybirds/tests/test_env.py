"""The gymnasium env: DeepPHY protocol, observations, keyframes, snapshots, packaged levels and their solutions."""

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import icprl_core
from icprl_core.models import DecisionRequest
from icprl_core.prompting import vla_prompt
from icprl_core.tasks import UnknownSplit, UnknownTask
from icprl_core.testing import check_env_plugin
from icprl_envs_angrybirds import GYM_ID
from icprl_envs_angrybirds.env import AngryBirdsEnv
from icprl_envs_angrybirds.env import IMAGE_SHAPE
from icprl_envs_angrybirds.tasks import packaged_tasks


@pytest.fixture(scope="module")
def env():
    return AngryBirdsEnv(record_keyframes=False)


def test_check_env_passes():
    check_env(gymnasium.make(GYM_ID).unwrapped)


def test_registered_names():
    assert isinstance(icprl_core.make("angrybirds"), AngryBirdsEnv)
    assert isinstance(gymnasium.make(GYM_ID, render_mode="rgb_array").unwrapped, AngryBirdsEnv)


def test_conforms_to_the_env_contract():
    report = check_env_plugin("angrybirds", tasks=20)
    assert any(check.endswith("[train train-1-01]") for check in report.checks)


def test_import_reads_no_levels():
    code = ("import icprl_envs_angrybirds.env\nfrom icprl_envs_angrybirds.tasks import packaged_tasks\n"
            "print(packaged_tasks.cache_info().currsize)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "0"


def test_task_set_has_34_test_levels_in_two_sets(env):
    test = env.task_ids("test")
    assert len(test) == len(set(test)) == 34
    assert len(env.task_ids("set1")) == 21 and len(env.task_ids("set2")) == 13
    assert test[:4] == ["1-01", "2-01", "1-02", "2-02"]
    assert env.tasks.splits == ("set1", "set2", "test", "train")
    with pytest.raises(UnknownSplit, match="angrybirds has no split 'nope'; its splits: set1, set2, test, train"):
        env.task_ids("nope")
    with pytest.raises(UnknownTask, match="'9-99'"):
        env.reset(options={"task_id": "9-99"})


def test_train_split_is_generated_levels_apart_from_the_test_levels(env):
    tasks = packaged_tasks()
    train = env.task_ids("train")
    assert len(train) >= 24 and train[:4] == ["train-1-01", "train-2-01", "train-1-02", "train-2-02"]
    assert not set(train) & set(env.task_ids("test"))
    test_scenes = {tasks.levels[t].model_copy(update={"id": ""}) for t in env.task_ids("test")}
    assert not any(tasks.levels[t].model_copy(update={"id": ""}) in test_scenes for t in train)
    assert all(env.solutions(t) for t in train)


def test_protocol_follows_the_level(env):
    tasks = packaged_tasks()
    fresh = AngryBirdsEnv(record_keyframes=False)
    assert fresh.protocol.max_steps_per_attempt == max(len(lv.birds) for lv in tasks.levels.values())
    assert env.protocol.max_attempts == 1
    assert env.protocol.default_strategy == "perturbation"
    for task_id in ("1-01", "2-13", "train-1-01"):
        env.reset(options={"task_id": task_id})
        birds = len(tasks.levels[task_id].birds)
        assert env.protocol.max_steps_per_attempt == birds
        request = DecisionRequest(env="angrybirds", task_id=task_id, protocol=env.protocol,
                                  observation=env.observation, attempt=1, seed=0, codec=env.codec)
        assert f"at most {birds} shots (one per bird)" in vla_prompt(request).text


def test_every_level_is_solved_by_its_recorded_play_and_not_by_doing_nothing(env):
    tasks = packaged_tasks()
    for task_id in [*env.task_ids("test"), *env.task_ids("train")]:
        level = tasks.levels[task_id]
        [play] = env.solutions(task_id)
        assert 1 <= len(play) <= len(level.birds)
        assert [env.codec.format(env.codec.parse(text)) for text in play] == list(play)
        assert [env.codec.parse(text) for text in play] == list(tasks.solutions[task_id])
        env.reset(options={"task_id": task_id})
        for text in play:
            _, reward, terminated, truncated, info = env.step(text)
            assert info["valid"]
        assert reward == 1.0 and terminated and info["solved"] and info["progress"] == 1.0, task_id
        env.reset(options={"task_id": task_id})
        for _ in level.birds:
            _, reward, terminated, truncated, info = env.step("pass")
        assert not info["solved"] and reward == 0.0 and (terminated or truncated), task_id


def test_test_solutions_are_the_published_ones(env):
    assert env.solutions("1-01") == [("[shoot(angle=78, power=0.64)]", "[shoot(angle=59, power=0.85)]")]
    with pytest.raises(UnknownTask):
        env.solutions("9-99")


def test_invalid_action_uses_the_bird_and_says_why():
    env = AngryBirdsEnv(record_keyframes=False)
    task_id = next(t for t in env.task_ids() if len(packaged_tasks().levels[t].birds) >= 2)
    env.reset(options={"task_id": task_id})
    birds = len(env.world.birds_left)
    _, reward, terminated, truncated, info = env.step("[shoot(angle=120, power=0.5)]")
    assert not info["valid"] and "angle must be between 0 and 90" in info["error"]
    assert len(env.world.birds_left) == birds - 1 and not (terminated or truncated)


def test_observation_text_and_keyframes():
    env = AngryBirdsEnv()
    obs, info = env.reset(options={"task_id": "1-05"})
    assert obs["image"].shape == obs["annotated"].shape == (*IMAGE_SHAPE, 3)
    assert not np.array_equal(obs["image"], obs["annotated"])
    assert "Bird on the slingshot" in obs["text"] and "Pigs left" in obs["text"]
    _, _, _, _, info = env.step({"angle": 30, "power": 0.8})
    assert info["valid"] and len(info["keyframes"]) == 5
    assert all(frame.shape == (*IMAGE_SHAPE, 3) for frame in info["keyframes"])
    assert info["events"][-1].endswith("birds left.")


def test_snapshot_restore_is_exact():
    env = AngryBirdsEnv(record_keyframes=False)
    task_id = next(t for t in env.task_ids() if len(packaged_tasks().levels[t].birds) >= 3)
    env.reset(options={"task_id": task_id})
    env.step("[shoot(angle=35, power=0.85)]")
    snap, pose, text = env.snapshot(), env.world.pose(), env.observation.text
    env.step("[shoot(angle=60, power=0.7)]")
    env.restore(snap)
    assert env.world.pose() == pose and env.observation.text == text


def test_plays_science_birds_level_files(reference_levels):
    env = AngryBirdsEnv(task_file=reference_levels, record_keyframes=False)
    assert env.task_ids() == [p.stem for p in reference_levels] and env.tasks.splits == ("test",)
    assert env.solutions("level-2") == []
    env.reset(options={"task_id": "level-2"})
    assert env.protocol.max_steps_per_attempt == 4
    steps = 0
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step("[shoot(angle=50, power=1.0)]")
        done, steps = terminated or truncated, steps + 1
    assert steps <= 4 and 0.0 <= info["progress"] <= 1.0
    one = AngryBirdsEnv(task_file=str(reference_levels[0]), record_keyframes=False)
    assert one.task_ids() == [reference_levels[0].stem]


def test_options_are_validated():
    with pytest.raises(ValueError, match="life_quirk"):
        AngryBirdsEnv(life_quirk="false")
    quirky = AngryBirdsEnv(life_quirk=True, record_keyframes=False)
    quirky.reset(options={"task_id": "1-01"})
    assert {t.life for t in quirky.world.alive("block")} <= {5.0}
