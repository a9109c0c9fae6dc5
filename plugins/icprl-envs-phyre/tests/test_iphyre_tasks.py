"""The project's own 40 games: groups, split, and recorded solutions that the simulator confirms; the loaders."""

import gzip
import itertools
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from icprl_envs_phyre.iphyre.build_tasks import PAPER_MOCK, TEST_PER_GROUP, choose_test, expected_mock, variant
from icprl_envs_phyre.iphyre.codec import IPhyreCodec
from icprl_envs_phyre.iphyre.env import IPhyreEnv
from icprl_envs_phyre.iphyre.physics import World, run_plan
from icprl_envs_phyre.iphyre.tasks import GROUPS, load_iphyre_package, load_own, load_task_file, parse_task_file

REFERENCE = Path("/work/shared/reference/iphyre/games_and_solutions_dev.json")


@pytest.fixture(scope="module")
def own():
    return load_own()


def test_forty_games_in_four_groups_of_ten_split_train_test(own):
    assert len(own.games) == 40
    assert {g: sum(x.group == g for x in own.games) for g in GROUPS} == {g: 10 for g in GROUPS}
    train, test = own.split("train"), own.split("test")
    assert len(train) == len(test) == 20 and not set(train) & set(test)
    assert [own.game(n).group for n in test[:4]] == list(GROUPS)  # round-robin over the groups
    assert all(sum(own.game(n).group == g for n in test) == TEST_PER_GROUP for g in GROUPS)
    with pytest.raises(KeyError, match="no split"):
        own.split("validation")


def test_the_stored_test_split_is_the_rules_choice(own):
    """The data file's split is what `choose_test` picks from the stored MOCK rates (so a rebuild reproduces it)."""
    assert sorted(own.split("test")) == sorted(choose_test(list(own.games)))


def _cost(games, names):
    at1, at10 = expected_mock([g.mock_success_rate for g in games if g.name in names])
    return (at1 / PAPER_MOCK[0] - 1) ** 2 + (at10 / PAPER_MOCK[1] - 1) ** 2


def test_choose_test_finds_the_split_closest_to_the_papers_mock(own):
    """Against brute force on a small pool: 4 groups of 6 games with random rates (6^4 choices)."""
    rng = np.random.default_rng(3)
    base = own.games[0]
    games = [
        base.model_copy(update={"name": f"{g}_{k}", "group": g, "mock_success_rate": int(rng.integers(0, 101)) / 200})
        for g in GROUPS
        for k in range(6)
    ]
    picked = choose_test(games)
    groups = [[x.name for x in games if x.group == g] for g in GROUPS]
    best = min(
        _cost(games, set(itertools.chain(*choice)))
        for choice in itertools.product(*(itertools.combinations(m, TEST_PER_GROUP) for m in groups))
    )
    assert len(picked) == 4 * TEST_PER_GROUP and _cost(games, set(picked)) == pytest.approx(best, abs=1e-12)


@pytest.mark.parametrize("fps", ["10", "60"])
def test_every_recorded_solution_solves_and_no_game_is_solved_by_waiting(own, fps):
    for game in own.games:
        plans = game.solutions.get(fps, ())
        if fps == "10":
            assert len(plans) >= 3, game.name
        for clicks in plans:
            assert run_plan(game.params, IPhyreCodec.plan(clicks).clicks, int(fps)).solved, (game.name, fps, clicks)
        assert not run_plan(game.params, [], int(fps)).solved, game.name


def test_each_gray_block_is_removed_by_a_click_on_its_own_centre(own):
    for game in own.games:
        for index, block in enumerate(game.params.eliminable_blocks):
            with World(game.params) as world:
                assert world.eliminate(index) == block


def test_own_schema_round_trips_through_a_task_file(own, tmp_path):
    path = tmp_path / "own.json.gz"
    with gzip.open(path, "wt") as f:
        json.dump({"games": [g.model_dump(mode="json") for g in own.games], "splits": {"test": own.split("test")}}, f)
    loaded = load_task_file(path)
    assert loaded.split("test") == own.split("test") and loaded.game(own.games[0].name) == own.games[0]


def test_task_files_are_validated():
    with pytest.raises(ValueError, match="not an I-PHYRE task file"):
        parse_task_file([1, 2, 3], "bad")
    params = {"block": [[[0, 10], [50, 10]]], "ball": [[25, 0, 5]], "eli": [1, 0], "dynamic": [0, 1]}
    with pytest.raises(ValueError, match="unknown games"):
        parse_task_file({"games": [{"name": "a", "params": params}], "splits": {"test": ["x"]}}, "bad")
    with pytest.raises(ValueError, match="at least 1"):
        parse_task_file({"games": []}, "empty")
    with pytest.raises(ValueError, match="unique"):
        parse_task_file({"games": [{"name": "a", "params": params}, {"name": "a", "params": params}]}, "dup")
    mapping = parse_task_file({"one": params}, "paras")
    assert mapping.split("test") == ["one"] and mapping.game("one").params.eliminable_blocks == (0,)


def test_variants_are_seeded_and_stay_on_screen(own):
    base = own.games[0].params
    a, b = variant(base, np.random.default_rng(7)), variant(base, np.random.default_rng(7))
    assert a == b and a != base
    for (x1, y1), (x2, y2) in a.block:
        assert 0 <= min(x1, x2) and max(x1, x2) <= 600 and 0 <= min(y1, y2) and max(y1, y2) <= 600
    assert a.eli == base.eli and a.dynamic == base.dynamic and a.joint == base.joint


@pytest.mark.skipif(not REFERENCE.exists(), reason="reference data not present")
def test_the_iphyre_packages_games_are_a_task_set_when_it_is_importable(monkeypatch):
    reference = json.loads(REFERENCE.read_text())
    games = types.ModuleType("iphyre.games")  # what `iphyre.games` holds: GAMES (names in order) and PARAS
    games.GAMES = [g["name"] for g in reference["games"]]
    games.PARAS = {g["name"]: g["params"] for g in reference["games"]}
    monkeypatch.setitem(sys.modules, "iphyre", types.ModuleType("iphyre"))
    monkeypatch.setitem(sys.modules, "iphyre.games", games)
    env = IPhyreEnv(task_set="iphyre")
    assert len(env.task_ids("test")) == 40 and env.tasks.game("multi_ball_stack").group == "multi_ball"
    env.reset(options={"task_id": "pendulum"})
    assert env.step('[{"time": 1.45, "index": 0}, {"time": 2.65, "index": 1}]')[4]["solved"]


def test_task_set_iphyre_without_the_package_says_what_is_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "iphyre", None)  # makes `import iphyre` fail
    with pytest.raises(RuntimeError, match="needs the iphyre package"):
        load_iphyre_package()
