"""PoolEnv: gymnasium's checker, DeepPHY's protocol between shots, info, snapshots, keyframes, task files."""

import gzip
import json
import math
import os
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
from icprl_envs_pool.env import PoolEnv
from icprl_envs_pool.physics import default_physics
from icprl_envs_pool.play import free_spot
from icprl_envs_pool.tasks import PoolTask, read_task_file, seeded_rack

PHYS = default_physics()
W, L, R = PHYS.table.w, PHYS.table.l, PHYS.ball.R
STRAIGHT_IN = {"cue": (0.38209324112129023, 1.0924506418327813), "1": (0.7, 1.55), "9": (0.2, 0.3)}


def _games_file(tmp_path, games):
    path = tmp_path / "games.json"
    path.write_text(json.dumps({"games": [{"game": k, "balls": b} for k, b in enumerate(games)]}))
    return str(path)


def test_check_env_passes():
    env = PoolEnv(record_keyframes=False)
    check_env(env, skip_render_check=False)


def test_make_by_name_and_gym_id():
    env = icprl_core.make("pooltool", record_keyframes=False)
    assert isinstance(env, PoolEnv) and env.protocol.max_attempts == 15 and not env.protocol.resets_between_attempts
    assert env.protocol.default_strategy == "lcb" and not env.protocol.resets_between_attempts
    assert len(env.task_ids("test")) == 100 and env.task_ids("test")[0] == "game-0"
    assert len(env.task_ids("train")) == 100 and not set(env.task_ids("train")) & set(env.task_ids("test"))
    assert env.task_ids("all") == [f"game-{g}" for g in range(200)] and env.tasks.splits == ("test", "all", "train")
    with pytest.raises(UnknownSplit, match="pooltool has no split 'within-test'; its splits: test, all, train"):
        env.task_ids("within-test")
    assert isinstance(gymnasium.make("icprl_envs_pool:icprl/Pooltool-v0").unwrapped, PoolEnv)


def test_recorded_solutions_replay_and_win_on_their_last_shot():
    env = PoolEnv(record_keyframes=False)
    for task_id in env.task_ids("test")[:2]:
        env.reset(options={"task_id": task_id})
        (solution,) = env.solutions(task_id)  # one solving play per game: its recorded shots
        assert solution == tuple(env.task(task_id).solution) and 1 <= len(solution) <= 15
        for k, text in enumerate(solution, start=1):
            _, reward, terminated, truncated, info = env.step(text)
            assert info["valid"] and (reward == 1.0) == (k == len(solution))
        assert terminated and info["solved"] and info["nine_pocketed"] and info["progress"] == 1.0


def test_shot_info_and_the_table_carrying_over(tmp_path):
    env = PoolEnv(task_file=_games_file(tmp_path, [STRAIGHT_IN]), record_keyframes=True)
    obs, _ = env.reset(options={"task_id": "game-0"})
    assert obs["image"].shape == (512, 272, 3) and "Target (lowest ball on the table): 1" in obs["text"]
    _, reward, terminated, truncated, info = env.step("Speed: Low, Strikespot: Middle Center Spin")
    assert info["pocketed"] == ["1"] and info["cue_scratch"] is False and info["first_ball_hit"] == "1"
    assert info["legal"] and info["foul"] is None and not info["solved"] and reward == 0.0
    assert not terminated and not truncated and info["progress"] == pytest.approx(0.1)
    assert len(info["keyframes"]) == 5 and info["keyframes"][0].shape == (512, 272, 3)
    assert any("fell into the top-right pocket" in e for e in info["events"])
    balls = env.system.positions()
    assert "1" not in balls and "cue" in balls  # pocketed balls stay down, the cue ball stays where it stopped
    assert "Target (lowest ball on the table): 9" in env.observation.text


def test_scratched_cue_ball_is_respotted_and_nudged_off_a_ball(tmp_path):
    follow_in = dict(STRAIGHT_IN, **{"9": (W / 2, L / 4)})  # the 9 sits on the respot point
    env = PoolEnv(task_file=_games_file(tmp_path, [follow_in]), record_keyframes=False)
    env.reset(options={"task_id": "game-0"})
    _, _, _, _, info = env.step("Speed: Medium, Strikespot: Top Center Spin")  # follows the 1 into the pocket
    assert info["cue_scratch"] and not info["legal"] and info["foul"] == "Cue ball in pocket!"
    env.step('{"phi": 0, "V0": 0.5}')
    assert env.task_id == "game-0" and env.system.positions()["cue"] != (W / 2, L / 4)
    spot = free_spot(PHYS, {"9": (W / 2, L / 4)}, (W / 2, L / 4))
    assert math.dist(spot, (W / 2, L / 4)) == pytest.approx(2 * R, abs=R / 8 + 1e-9)
    assert free_spot(PHYS, {}, (W / 2, L / 4)) == (W / 2, L / 4)


def test_invalid_answer_uses_the_shot_and_leaves_the_table():
    env = PoolEnv(record_keyframes=False)
    env.reset(options={"task_id": "game-3"})
    before = env.system.positions()
    _, reward, terminated, truncated, info = env.step("I would hit it softly")
    assert not info["valid"] and "Speed" in info["error"] and reward == 0.0 and not terminated
    assert env.system.positions() == before


def test_fifteen_shots_truncate_the_game():
    env = PoolEnv(record_keyframes=False)
    env.reset(options={"task_id": "game-0"})
    for k in range(15):
        _, _, terminated, truncated, _ = env.step("nothing")
    assert truncated and not terminated


def test_legal_rules_need_the_nine_on_a_legal_shot(tmp_path):
    combo = {"cue": STRAIGHT_IN["cue"], "9": (0.7, 1.55), "1": (0.2, 0.3)}  # the 9 lies on the line, the 1 elsewhere
    path = _games_file(tmp_path, [combo])
    shot = '{"phi": 55.20830338479671, "V0": 2.0, "a": 0.0, "b": 0.0}'
    env = PoolEnv(task_file=path, record_keyframes=False)
    env.reset(options={"task_id": "game-0"})
    _, reward, terminated, _, info = env.step(shot)
    assert info["nine_pocketed"] and info["solved"] and reward == 1.0 and terminated  # DeepPHY's criterion
    assert info["win_deepphy"] and not info["win_legal"] and info["foul"] == "Lowest ball not hit first"
    strict = PoolEnv(task_file=path, record_keyframes=False, rules="legal")
    strict.reset(options={"task_id": "game-0"})
    _, reward, terminated, _, info = strict.step(shot)
    assert not info["solved"] and reward == 0.0 and terminated  # the 9 is down: the game is lost
    with pytest.raises(ValueError):
        PoolEnv(rules="bca")


def test_snapshot_restore_is_exact():
    env = PoolEnv(record_keyframes=False)
    env.reset(options={"task_id": "game-5"})
    env.step("Speed: High, Strikespot: Middle Center Spin")
    snap = env.snapshot()
    _, _, _, _, first = env.step("Speed: Low, Strikespot: Bottom Left Spin")
    after = env.system.positions()
    env.restore(snap)
    _, _, _, _, again = env.step("Speed: Low, Strikespot: Bottom Left Spin")
    assert env.system.positions() == after and again["pocketed"] == first["pocketed"]
    with pytest.raises(TypeError):
        env.restore("not a snapshot")


def test_reference_task_files_racks_and_single_shot_layouts(tmp_path):
    racks = tmp_path / "racks_dev.json"
    rack = {"game": 7, "seed": 7, "ball_order": [], "balls": seeded_rack(7)}
    racks.write_text(json.dumps({"split": "dev", "games": [rack]}))
    layouts = tmp_path / "single_shots_dev.json"
    layout = {"layout": 3, "cue_xy": [0.3, 1.0], "obj_id": "1", "obj_xy": [0.7, 1.55]}
    layouts.write_text(json.dumps({"layouts": [layout], "cases": []}))
    assert PoolEnv(task_file=str(racks), record_keyframes=False).task_ids("test") == ["game-7"]
    env = PoolEnv(task_file=str(layouts), record_keyframes=False)
    env.reset(options={"task_id": "layout-3"})
    assert set(env.system.positions()) == {"cue", "1"}
    gz = tmp_path / "games.json.gz"
    gz.write_bytes(gzip.compress(racks.read_bytes()))
    assert read_task_file(gz).index.ids("test") == ["game-7"]
    with pytest.raises(UnknownTask, match="pooltool has no task 'layout-99'"):
        env.reset(options={"task_id": "layout-99"})


def test_task_validation_rejects_bad_levels():
    with pytest.raises(ValueError, match="overlap"):
        PoolTask(task_id="x", balls={"cue": (0.5, 0.5), "1": (0.5, 0.51)})
    with pytest.raises(ValueError, match="playing area"):
        PoolTask(task_id="x", balls={"cue": (0.5, 0.5), "1": (1.5, 0.5)})
    with pytest.raises(ValueError, match="unknown ball"):
        PoolTask(task_id="x", balls={"cue": (0.5, 0.5), "15": (0.2, 0.5)})


def test_racks_are_seeded_and_independent_of_the_hash_seed():
    rack = seeded_rack(11)
    assert rack == seeded_rack(11) and rack != seeded_rack(12)
    assert rack["1"][1] == pytest.approx(0.75 * L, abs=R) and set(rack) == {"cue", *map(str, range(1, 10))}
    ids = list(rack)
    assert min(math.dist(rack[a], rack[b]) for a in ids for b in ids if a < b) > 2 * R
    code = "import json; from icprl_envs_pool.tasks import seeded_rack; print(json.dumps(seeded_rack(11)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONHASHSEED": "123"}).stdout
    assert {k: tuple(v) for k, v in json.loads(out).items()} == rack


def test_annotated_image_differs_and_progress_counts_balls():
    env = PoolEnv(record_keyframes=False)
    env.reset(options={"task_id": "game-0"})
    obs = env.observation
    assert obs.image.dtype == np.uint8 and not np.array_equal(obs.image, obs.annotated)
    assert env._progress() == 0.0


def test_single_shot_layout_ends_when_its_ball_is_down(tmp_path):
    layouts = tmp_path / "single_shots_dev.json"
    layouts.write_text(json.dumps({"layouts": [{"layout": 0, "cue_xy": list(STRAIGHT_IN["cue"]), "obj_id": "1",
                                                "obj_xy": [0.7, 1.55]}]}))
    env = PoolEnv(task_file=str(layouts), record_keyframes=False)
    env.reset(options={"task_id": "layout-0"})
    _, reward, terminated, _, info = env.step("Speed: Low, Strikespot: Middle Center Spin")
    assert info["pocketed"] == ["1"] and terminated and reward == 0.0  # nothing is left to aim at


def test_the_prompt_a_policy_receives_names_the_shot_the_target_and_the_table(tmp_path):
    follow_in = dict(STRAIGHT_IN, **{"9": (W / 2, L / 4)})  # the 9 sits on the respot point
    env = PoolEnv(task_file=_games_file(tmp_path, [follow_in]), record_keyframes=False)

    def prompt(attempt: int) -> str:
        request = DecisionRequest(env="pooltool", task_id="game-0", protocol=env.protocol,
                                  observation=env.observation, attempt=attempt, seed=0, codec=env.codec)
        return vla_prompt(request).text

    env.reset(options={"task_id": "game-0"})
    first = prompt(1)
    assert env.codec.instructions.strip() in first and "Goal: pocket the 9-ball within 15 shots." in first
    assert "Shot 1 of 15. Target (lowest ball on the table): 1." in first and "Pocketed so far: none." in first
    assert "$" not in first and "This is shot 1 of 15." in first
    env.step("Speed: Medium, Strikespot: Top Center Spin")  # the 1 goes down and the cue ball follows it
    x, y = free_spot(PHYS, {"9": (W / 2, L / 4)}, (W / 2, L / 4))
    second = prompt(2)
    assert "Shot 2 of 15. Target (lowest ball on the table): 9." in second and "Pocketed so far: 1." in second
    assert f"cue ({x:.3f}, {y:.3f})" in second and "This is shot 2 of 15." in second
