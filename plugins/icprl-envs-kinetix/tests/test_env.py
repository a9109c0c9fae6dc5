"""KinetixEnv: gymnasium's checker, the protocol, invalid actions, keyframes, snapshots, the own task set."""

import json
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import icprl_core
from icprl_envs_kinetix.codec import codec_for_level
from icprl_envs_kinetix.env import KinetixEnv
from icprl_envs_kinetix.physics import EVENT_GOAL
from icprl_envs_kinetix.play import REPEAT
from icprl_envs_kinetix.solver import replay
from icprl_envs_kinetix.tasks import OwnLevels

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def env():
    return KinetixEnv()


def test_check_env_passes():
    import gymnasium

    check_env(gymnasium.make("icprl/Kinetix-v0", render_mode="rgb_array").unwrapped, skip_render_check=False)


def test_registered_name_and_gym_id_build_the_env():
    import gymnasium

    assert isinstance(icprl_core.make("kinetix").unwrapped, KinetixEnv)
    assert isinstance(gymnasium.make("icprl/Kinetix-v0", render_mode="rgb_array").unwrapped, KinetixEnv)


def test_protocol_is_deepphys(env):
    p = env.protocol
    assert (p.max_attempts, p.max_steps_per_attempt, p.default_strategy) == (1, 16, "lcb")
    assert "$state" in p.prompts.vla_template and "$action" in p.prompts.wm_template


def test_order_interleaves_sizes(env):
    ids = env.task_ids("test")
    assert len(ids) >= 74 and len(set(ids)) == len(ids)
    assert [i.split("/")[0] for i in ids[:3]] == ["s", "m", "l"]


def test_invalid_action_uses_the_step_and_the_world_runs_on(env):
    env.reset(options={"task_id": env.task_ids()[0]})
    obs, reward, terminated, truncated, info = env.step("[9, 9, 9, 9, 9, 9, 9]")
    assert not info["valid"] and "expected" in info["error"]
    assert env.env_step == 16 and reward == 0.0
    assert obs["image"].shape == (320, 320, 3)


def test_recorded_solution_solves_through_the_env_with_keyframes(env):
    task = OwnLevels().file.tasks[0]
    env.reset(options={"task_id": task.task_id})
    for vector in task.solution:
        obs, reward, terminated, truncated, info = env.step(list(vector))
        assert info["valid"]
        assert len(info["keyframes"]) == 5 and info["keyframes"][0].shape == (320, 320, 3)
    assert terminated and reward == 1.0 and info["solved"] and info["progress"] > 0
    assert info["env_step"] == task.solution_steps
    assert any("solved" in e for e in info["events"])


def test_snapshot_restore_is_exact(env):
    task = OwnLevels().file.tasks[1]
    env.reset(options={"task_id": task.task_id})
    env.step("[" + ", ".join("1" for _ in range(env.codec.length)) + "]")
    snap = env.snapshot()
    env.step(env.codec.format(env.codec.actions()[-1]))
    after = env.world.poses()
    env.restore(snap)
    env.step(env.codec.format(env.codec.actions()[-1]))
    assert env.world.poses() == after


def test_every_own_level_is_solved_by_its_recorded_solution_and_not_by_doing_nothing():
    levels = OwnLevels()
    for task in levels.file.tasks:
        codec = codec_for_level(task.level)
        result = replay(task.level, [codec.from_vector(v) for v in task.solution])
        assert (result.event, result.env_step) == (EVENT_GOAL, task.solution_steps), task.task_id
        assert replay(task.level, []).event != EVENT_GOAL, task.task_id


def test_official_levels_load_and_bind_like_kinetix(level_dir):
    env = KinetixEnv(level_dir=level_dir)
    ids = env.task_ids()
    assert len(ids) == 74 and ids[0] == "s/h0_weak_thrust"
    env.reset(options={"task_id": "m/h7_car_flip"})
    assert (env.codec.motor_slots, env.codec.thruster_slots) == ((0,), (0, 1))
    env.reset(options={"task_id": "s/h8_unicycle_balance"})
    assert env.codec.motor_slots == (1,)
    assert env.codec.deepphy_counts == (1, 0)


def test_official_reference_rollouts_replay(level_dir):
    """Real-Kinetix rollouts (tests/data, cut from the reference data): the same outcome, about the same end step."""
    reference = json.loads((DATA / "reference_rollouts.json").read_text())
    env = KinetixEnv(level_dir=level_dir, record_keyframes=False)
    for entry in reference["levels"]:
        task_id = f"{entry['size']}/{entry['name']}"
        for rollout in entry["rollouts"]:
            env.reset(options={"task_id": task_id})
            for vector in rollout["actions"]:
                _, _, terminated, truncated, info = env.step({"motors": vector[:4], "thrusters": vector[4:]})
                assert info["valid"], info["error"]
                if terminated or truncated:
                    break
            assert info["solved"] == rollout["success"], (task_id, rollout["seq_id"])
            assert abs(info["env_step"] - rollout["done_env_step"]) <= 8, (task_id, rollout["seq_id"])


def test_mock_answers_are_played_as_valid_actions_of_the_level(env):
    """MOCK writes Kinetix's full slot form; the env plays it as the level's compact action, every entry in range."""
    rng = np.random.default_rng(0)
    for task_id in env.task_ids()[:6]:
        env.reset(options={"task_id": task_id})
        _, _, _, _, info = env.step(env.codec.mock(rng, []))
        assert info["valid"], (task_id, info["error"])
        vector = json.loads(info["action_text"])
        assert len(vector) == env.codec.length and all(0 <= v <= 2 for v in vector), (task_id, vector)
        assert info["env_step"] in range(1, REPEAT + 1)


def test_annotated_view_labels_motors_and_thrusters(env):
    task_id = next(t for t in env.task_ids() if t.startswith("m/side_thrusters"))
    obs, _ = env.reset(options={"task_id": task_id})
    changed = np.any(obs["annotated"] != obs["image"], axis=2)
    assert changed.sum() > 100  # two label boxes, T1 and T2
    assert "T1 fires 1 thruster; T2 fires 1 thruster" in obs["text"]
