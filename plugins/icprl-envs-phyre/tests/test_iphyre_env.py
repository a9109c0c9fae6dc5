"""The `iphyre` environment: gymnasium's checker, the attempt protocol, keyframes, events, options and failures."""

from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import icprl_core
from icprl_core.tasks import TaskFileError, UnknownSplit, UnknownTask
from icprl_core.testing import check_env_plugin, reference_path
from icprl_envs_phyre.iphyre.codec import IPhyrePlan
from icprl_envs_phyre.iphyre.env import IPhyreEnv
from icprl_envs_phyre.iphyre.game import Click

FIXTURE = Path(__file__).parent / "data" / "iphyre" / "reference_games.json"  # 7 official games, see its README
REFERENCE = reference_path("iphyre", "games_and_solutions_dev.json")  # all 40, where this machine has them
PENDULUM_SOLUTION = '```json\n[{"time": 1.45, "index": 0}, {"time": 2.65, "index": 1}]\n```'


@pytest.fixture(scope="module")
def official():
    return IPhyreEnv(task_file=str(FIXTURE))


def test_the_own_games_meet_the_env_contract():
    check_env_plugin("iphyre", tasks=20)


def test_a_reference_file_meets_the_env_contract():
    check_env_plugin("iphyre", tasks=20, options={"task_file": str(FIXTURE)})


def test_check_env_passes_on_the_own_games():
    env = gymnasium.make("icprl_envs_phyre:icprl/IPHYRE-v0").unwrapped  # through make, so it has a spec
    check_env(env, skip_render_check=False)


def test_make_by_name_and_gymnasium_id():
    env = icprl_core.make("iphyre", render_mode="rgb_array")
    assert isinstance(env, IPhyreEnv) and env.protocol.max_attempts == 10
    assert env.protocol.default_strategy == "perturbation" and env.fps == 10
    gym_env = gymnasium.make("icprl_envs_phyre:icprl/IPHYRE-v0")
    assert isinstance(gym_env.unwrapped, IPhyreEnv)


def test_a_known_solution_solves_in_one_step_with_five_keyframes_and_events(official):
    obs, info = official.reset(options={"task_id": "pendulum"})
    assert obs["image"].shape == (600, 600, 3) and info["progress"] == 0.0
    assert "Gray block 1" in obs["text"]
    _, reward, terminated, truncated, info = official.step(PENDULUM_SOLUTION)
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert info["valid"] and info["solved"] and info["progress"] == 1.0 and info["solved_time"] == 7.8
    assert info["click_steps"] == [15, 27] and info["steps_simulated"] == 78
    assert len(info["keyframes"]) == 5 and all(k.shape == (600, 600, 3) for k in info["keyframes"])
    assert not np.array_equal(info["keyframes"][0], info["keyframes"][-1])
    assert info["events"][0] == "At 1.5 s gray block 0 was eliminated."
    assert info["events"][-1].startswith("Solved at 7.8 s")


def test_an_invalid_plan_uses_the_attempt_and_says_why(official):
    official.reset(options={"task_id": "pendulum"})
    _, reward, terminated, _, info = official.step('[{"time": 1.0, "index": 5}]')
    assert reward == 0.0 and terminated and not info["valid"] and not info["solved"]
    assert "index 5 is out of range" in info["error"]


def test_a_failed_plan_reports_the_balls_left_and_partial_progress(official):
    official.reset(options={"task_id": "multi_ball_hinder"})
    _, reward, terminated, _, info = official.step("[]")
    assert reward == 0.0 and terminated and not info["solved"] and info["steps_simulated"] == 151
    assert info["events"][-1] == "Time is up at 15 s: 2 of 2 red balls are still in the scene."
    assert 0.0 <= info["progress"] < 1.0


def test_json_object_form_and_structured_actions_are_accepted(official):
    official.reset(options={"task_id": "pendulum"})
    assert official.step([{"time": 1.45, "index": 0}, {"time": 2.65, "index": 1}])[4]["solved"]
    official.reset(options={"task_id": "pendulum"})
    plan = IPhyrePlan(clicks=(Click(time=1.45, index=0), Click(time=2.65, index=1)))
    assert official.step(plan)[4]["solved"]


def test_snapshot_and_restore_replay_the_same_state(official):
    official.reset(options={"task_id": "pendulum"})
    snap = official.snapshot()
    _, _, _, _, first = official.step(PENDULUM_SOLUTION)
    official.restore(snap)
    _, _, _, _, again = official.step(PENDULUM_SOLUTION)
    assert first["steps_simulated"] == again["steps_simulated"] and again["solved"]


def test_fps_changes_the_physics_as_in_the_original():
    fast = IPhyreEnv(task_file=str(FIXTURE), fps=60, record_keyframes=False)
    fast.reset(options={"task_id": "multi_ball_lever"})
    assert not fast.step("[]")[4]["solved"]  # the original: fails at 60 fps ...
    slow = IPhyreEnv(task_file=str(FIXTURE), record_keyframes=False)
    slow.reset(options={"task_id": "multi_ball_lever"})
    info = slow.step("[]")[4]
    assert info["solved"] and info["solved_time"] == 9.7 and info["keyframes"] == []  # ... and solves at 10 fps


def test_reference_file_games_their_splits_and_solving_plays_load(official):
    groups_round_robin = ["support", "noisy_support", "support_hinder", "multi_ball_hinder", "pendulum",
                          "multi_ball_lever", "spring"]
    assert official.task_ids("test") == official.task_ids("all") == groups_round_robin
    assert official.tasks.splits == ("test", "all")  # a file without splits
    plays = official.solutions("pendulum")
    assert len(plays) == 3 and all(len(play) == 1 for play in plays)  # one text: the whole timed plan
    assert plays[0] == ('[{"time": 1.45, "index": 0}, {"time": 2.65, "index": 1}]',)
    with pytest.raises(UnknownSplit, match="iphyre has no split 'train'; its splits: test, all"):
        official.task_ids("train")


def test_solving_plays_are_those_recorded_at_the_envs_frame_rate():
    at_60 = IPhyreEnv(task_file=str(FIXTURE), fps=60, record_keyframes=False)
    plays = at_60.solutions("pendulum")
    assert len(plays) == 3 and plays != IPhyreEnv(task_file=str(FIXTURE)).solutions("pendulum")
    for play in plays:
        at_60.reset(options={"task_id": "pendulum"})
        assert at_60.step(play[0])[4]["solved"]
    assert IPhyreEnv(task_file=str(FIXTURE), fps=30).solutions("pendulum") == []  # none recorded at 30 fps


def test_envs_built_alike_share_one_task_index():
    """A worker builds one env per episode of its batch: the task set is indexed once per process and frame rate."""
    assert IPhyreEnv().tasks is IPhyreEnv(record_keyframes=False).tasks
    at_60 = IPhyreEnv(fps=60).tasks
    assert at_60 is not IPhyreEnv().tasks and at_60 is IPhyreEnv(fps=60).tasks
    assert at_60.ids("test") == IPhyreEnv().tasks.ids("test")


@pytest.mark.skipif(REFERENCE is None, reason="the whole reference file is not on this machine")
def test_the_whole_reference_file_loads_in_group_order():
    env = IPhyreEnv(task_file=str(REFERENCE))
    ids = env.task_ids("test")
    assert len(ids) == 40 and ids[:4] == ["support", "noisy_support", "support_hinder", "multi_ball_stack"]
    assert len(env.solutions("support")) == 3


def test_bad_options_and_unknown_tasks_are_refused_in_one_line(tmp_path):
    with pytest.raises(ValueError, match="fps must be"):
        IPhyreEnv(fps=0)
    with pytest.raises(ValueError, match="task_set must be"):
        IPhyreEnv(task_set="nope")
    bad = tmp_path / "bad.json"
    bad.write_text('{"g": {"block": [], "ball": [[1, 2, 3]], "eli": [0], "dynamic": [1]}}')
    with pytest.raises(TaskFileError, match=f"task file {bad}: g.block: .*at least 1") as refused:
        IPhyreEnv(task_file=str(bad))
    assert "\n" not in str(refused.value)
    env = IPhyreEnv()
    with pytest.raises(UnknownTask, match="iphyre has no task 'no_such_game'"):
        env.reset(options={"task_id": "no_such_game"})


def test_annotated_image_draws_ids_on_gray_blocks_only():
    env = IPhyreEnv()
    obs, _ = env.reset(seed=3)
    assert not np.array_equal(obs["image"], obs["annotated"])
    assert env.render().shape == (600, 600, 3)
