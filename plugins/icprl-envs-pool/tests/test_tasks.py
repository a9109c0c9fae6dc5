"""The task sets: the packaged games and their solving plays, pooltool's reference files, and the one-line errors a
user sees for a task file that cannot be played."""

import gzip
import json
from pathlib import Path

import pytest

from icprl_core.tasks import TaskFileError
from icprl_core.testing import reference_path
from icprl_envs_pool.codec import PoolCodec
from icprl_envs_pool.env import PoolEnv
from icprl_envs_pool.physics import cue_strike, default_physics
from icprl_envs_pool.solver import play
from icprl_envs_pool.tasks import default_tasks, read_task_file, seeded_rack

DATA = Path(__file__).parent / "data"
PHYS = default_physics()


def test_every_packaged_game_is_its_seeded_rack_with_one_canonical_solving_play():
    games, codec = default_tasks(), PoolCodec()
    assert list(games.tasks) == [f"game-{g}" for g in range(200)]
    for task_id, task in games.tasks.items():
        assert task.balls == seeded_rack(task.seed) and task_id == f"game-{task.seed}"
        (solution,) = games.index.solutions(task_id)
        assert solution == tuple(task.solution) and all(codec.format(codec.parse(t)) == t for t in solution)


def test_the_solver_replays_a_recorded_game_shot_for_shot_as_the_env_does():
    env, codec = PoolEnv(record_keyframes=False), PoolCodec()
    for task_id in ("game-0", "game-100"):
        (solution,) = env.solutions(task_id)
        assert play(dict(env.task(task_id).balls), list(solution), codec) == (True, len(solution))
        assert play(dict(env.task(task_id).balls), list(solution[:-1]), codec) == (False, len(solution) - 1)


def test_reference_racks_and_layouts_play_as_task_files():
    env = PoolEnv(task_file=str(DATA / "racks_dev_head.json"), record_keyframes=False)
    assert env.task_ids("test") == ["game-0", "game-1", "game-2"] and env.solutions("game-0") == []
    rack = json.loads((DATA / "racks_dev_head.json").read_text())["games"][0]["balls"]
    env.reset(options={"task_id": "game-0"})
    assert list(env.system.ids) == list(rack) and env.system.positions() == {b: tuple(p) for b, p in rack.items()}
    env = PoolEnv(task_file=str(DATA / "single_shots_dev_head.json"), record_keyframes=False)
    assert env.task_ids("all") == ["layout-0", "layout-1", "layout-2"]
    env.reset(options={"task_id": "layout-0"})
    assert env.system.positions() == {"cue": (0.38209324112129023, 1.0924506418327813), "1": (0.7, 1.55)}


@pytest.mark.parametrize("name", ["racks_dev.json", "single_shots_dev.json"])
def test_the_whole_reference_files_load(name):
    path = reference_path("pooltool", name)
    if path is None:
        pytest.skip(f"no pooltool reference data on this machine (shared/reference/pooltool/{name})")
    data = json.loads(path.read_text())
    assert len(read_task_file(path).tasks) == len(data.get("games") or data["layouts"])


def _check_strikes(cases):
    assert cases
    for case in cases:
        v, w = cue_strike(PHYS, case["V0"], case["phi"], case["a"], case["b"])
        assert list(v) == pytest.approx(case["v_xy"], abs=1e-12), case["option"]
        assert list(w) == pytest.approx(case["w_xyz"], abs=1e-11), case["option"]


def test_the_strike_matches_pooltools_strike_response():
    _check_strikes(json.loads((DATA / "strike_response_dev_head.json").read_text())["cases"])


def test_the_strike_matches_every_reference_strike_response():
    path = reference_path("pooltool", "strike_response_dev.json")
    if path is None:
        pytest.skip("no pooltool reference data on this machine (shared/reference/pooltool/strike_response_dev.json)")
    _check_strikes(json.loads(path.read_text())["cases"])


GOOD_GAME = {"game": 0, "balls": {"cue": [0.5, 0.5], "1": [0.5, 1.5]}}


@pytest.mark.parametrize(
    "content, says",
    [
        (b"not json", "not valid JSON"),
        (b"[" * 200_000 + b"]" * 200_000, "nested too deeply"),
        (b"[1, 2]", "expected a JSON object"),
        (b'{"rack": []}', "neither a racks/games file"),
        (json.dumps({"games": [{"game": 0, "balls": {"cue": [0.5, 0.5], "1": [0.5, 0.51]}}]}).encode(),
         "game-0: balls: balls cue and 1 overlap"),
        (json.dumps({"games": [{"game": 0, "balls": {"cue": [0.5, 0.5], "15": [0.2, 0.5]}}]}).encode(),
         "unknown ball id '15'"),
        (json.dumps({"games": [{"balls": {"cue": [0.5, 0.5], "1": [0.5, 1.5]}}]}).encode(),
         "games.0: a game needs `game`"),
        (json.dumps({"games": [{"game": 0, "balls": {"cue": ["x", 0.5], "1": [0.5, 1.5]}}]}).encode(),
         "games.0.balls.cue.0: Input should be a valid number"),
        (json.dumps({"games": [GOOD_GAME, GOOD_GAME]}).encode(), "two tasks share an id"),
        (json.dumps({"games": [GOOD_GAME], "splits": {"train": ["game-9"]}}).encode(),
         "split 'train' names 'game-9', which is not a task in the file"),
        (json.dumps({"games": [GOOD_GAME], "splits": {"train": ["game-0", "game-0"]}}).encode(),
         "split 'train' names a task twice"),
    ],
)
def test_a_bad_task_file_is_one_line_naming_it(tmp_path, content, says):
    path = tmp_path / "games.json"
    path.write_bytes(content)
    with pytest.raises(TaskFileError) as caught:
        PoolEnv(task_file=str(path))
    assert str(path) in str(caught.value) and says in str(caught.value) and "\n" not in str(caught.value)


def test_a_missing_or_gzipped_task_file(tmp_path):
    with pytest.raises(TaskFileError, match="does not exist"):
        PoolEnv(task_file=str(tmp_path / "nowhere.json"))
    path = tmp_path / "games.json.gz"
    path.write_bytes(gzip.compress(json.dumps({"games": [GOOD_GAME]}).encode()))
    assert PoolEnv(task_file=str(path)).task_ids("test") == ["game-0"]
