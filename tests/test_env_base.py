"""PhysicsEnv: gymnasium conformance, the attempt/step protocol, snapshot/restore, bad input."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from icprl_testenv.env import TossEnv


@pytest.mark.parametrize("mode", ["single", "steps", "carry"])
def test_check_env_passes(mode):
    check_env(TossEnv(mode=mode), skip_render_check=False)


def test_step_reports_validity_error_solved_progress_and_five_keyframes():
    env = TossEnv()
    obs, info = env.reset(options={"task_id": "toss-01"})
    assert set(obs) == {"image", "annotated", "text"} and info["task_id"] == "toss-01"
    _, reward, terminated, truncated, info = env.step("Angle: 45, Power: 3")
    assert info["valid"] and info["error"] is None and terminated and not truncated
    assert len(info["keyframes"]) == 5 and info["keyframes"][0].shape == (48, 96, 3)
    assert reward == float(info["solved"])
    env.reset(options={"task_id": "toss-01"})
    _, reward, terminated, _, info = env.step("Angle: 44, Power: 3")
    assert not info["valid"] and "angle 44" in info["error"] and terminated and reward == 0.0


def test_json_and_structured_actions_are_accepted():
    env = TossEnv()
    env.reset(options={"task_id": "toss-01"})
    assert env.step({"angle": 30, "power": 2})[4]["action_text"] == "Angle: 30, Power: 2"


def test_invalid_action_in_a_multi_step_attempt_uses_the_step():
    env = TossEnv(mode="steps")
    env.reset(options={"task_id": "toss-03"})
    _, _, terminated, truncated, info = env.step("rubbish")
    assert not info["valid"] and not terminated and not truncated
    for _ in range(3):
        *_, terminated, truncated, info = env.step("rubbish")
    assert truncated  # 4 steps used


def test_snapshot_restore_is_exact():
    env = TossEnv(mode="steps")
    env.reset(options={"task_id": "toss-05"})
    env.step("Angle: 45, Power: 2")
    snap = env.snapshot()
    before = env.observation.image.copy()
    env.step("Angle: 15, Power: 5")
    env.restore(snap)
    assert np.array_equal(env.observation.image, before)
    a = env.step("Angle: 75, Power: 1")
    env.restore(snap)
    b = env.step("Angle: 75, Power: 1")
    assert a[4]["progress"] == b[4]["progress"] and a[2:4] == b[2:4]


def test_reset_without_task_picks_one_from_the_seed_and_unknown_task_raises():
    env = TossEnv()
    assert env.reset(seed=3)[1]["task_id"] == TossEnv().reset(seed=3)[1]["task_id"]
    with pytest.raises(KeyError):
        env.reset(options={"task_id": "nope"})
    with pytest.raises(RuntimeError):
        TossEnv().step("Angle: 45, Power: 3")


def test_stepping_an_ended_episode_is_refused_and_act_does_not_render():
    env = TossEnv()
    env.reset(options={"task_id": "toss-01"})
    rendered = []
    original = env._render_raw
    env._render_raw = lambda: rendered.append(1) or original()
    reward, terminated, truncated, info = env.act("Angle: 45, Power: 3")
    assert terminated and not rendered and info["valid"]
    with pytest.raises(RuntimeError, match="ended"):
        env.step("Angle: 45, Power: 3")


def test_an_action_only_the_live_state_refuses_is_an_invalid_step():
    from icprl_core import InvalidAction

    class Picky(TossEnv):
        def _apply(self, action):
            if action.power == 5:
                raise InvalidAction("power 5 is used up")
            return super()._apply(action)

    env = Picky(mode="steps")
    env.reset(options={"task_id": "toss-01"})
    *_, terminated, truncated, info = env.step("Angle: 45, Power: 5")
    assert not info["valid"] and info["error"] == "power 5 is used up" and not terminated
