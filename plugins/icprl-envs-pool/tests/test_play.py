"""The one shot step (`play.py`) the env and the solver share: the cue ball's re-spot, the aim, what was pocketed."""

import json

import numpy as np
import pytest

from icprl_envs_pool.codec import PoolCodec
from icprl_envs_pool.env import PoolEnv
from icprl_envs_pool.physics import POCKETED, STATIONARY, BallSystem, default_physics
from icprl_envs_pool.play import aim_at, respot_cue, take_shot
from icprl_envs_pool.solver import play

PHYS = default_physics()
W, L, R = PHYS.table.w, PHYS.table.l, PHYS.ball.R
CUE_XY, ONE_XY = (0.38209324112129023, 1.0924506418327813), (0.7, 1.55)  # reference layout 0: the 1 straight in
FOLLOW_IN = {"cue": CUE_XY, "1": ONE_XY, "9": (0.2, 0.3)}
CODEC = PoolCodec()


def test_a_pocketed_cue_ball_comes_back_at_rest_on_the_respot():
    system = BallSystem(PHYS, {"cue": (0.3, 0.3), "1": (0.7, 1.55)})
    assert not respot_cue(system)
    system.s[0], system.v[0], system.w[0] = POCKETED, (1.0, 2.0), (3.0, 4.0, 5.0)  # left moving: must not carry over
    assert respot_cue(system)
    assert system.positions()["cue"] == PHYS.respot_xy and system.s[0] == STATIONARY
    assert not system.v[0].any() and not system.w[0].any()


def test_a_shot_aims_at_the_lowest_ball_and_says_what_fell():
    system = BallSystem(PHYS, FOLLOW_IN)
    shot = take_shot(system, CODEC.parse("Speed: Medium, Strikespot: Top Center Spin"))
    assert shot.target == "1" and shot.phi == pytest.approx(aim_at(CUE_XY, ONE_XY)) and not shot.respotted
    assert shot.pocketed == ["1", "cue"] and shot.start.positions() == shot.before == FOLLOW_IN
    again = take_shot(system, CODEC.parse('{"phi": 90, "V0": 0.5}'))
    assert again.respotted and again.target == "9" and again.phi == 90.0
    assert again.before["cue"] == PHYS.respot_xy and again.pocketed == []


def test_env_and_solver_play_a_scratch_the_same_way(tmp_path):
    """The solver's replay is the env's game: the same shots leave the same table, the re-spot included."""
    shots = ["Speed: Medium, Strikespot: Top Center Spin", "Speed: High, Strikespot: Bottom Left Spin"]
    system = BallSystem(PHYS, FOLLOW_IN)
    for text in shots:
        take_shot(system, CODEC.parse(text))
    path = tmp_path / "games.json"
    path.write_text(json.dumps({"games": [{"game": 0, "balls": FOLLOW_IN}]}))
    env = PoolEnv(task_file=str(path), record_keyframes=False)
    env.reset(options={"task_id": "game-0"})
    infos = [env.step(text)[-1] for text in shots]
    assert infos[0]["cue_scratch"] and infos[1]["cue_respotted"] and not env._done
    assert env.system.positions() == system.positions()
    assert np.array_equal(env.system.v, system.v) and np.array_equal(env.system.w, system.w)
    assert play(FOLLOW_IN, shots, CODEC) == (False, 2)
