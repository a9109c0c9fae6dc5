"""The project's own 40 games: groups, split, and recorded solutions that the simulator confirms; the loaders."""

import gzip
import itertools
import json
import sys
import types

import numpy as np
import pytest

from icprl_core.tasks import TaskFileError, UnknownSplit
from icprl_envs_phyre.iphyre.build_tasks import PAPER_MOCK, TEST_PER_GROUP, choose_test, expected_mock, variant
from icprl_envs_phyre.iphyre.codec import IPhyreCodec
from icprl_envs_phyre.iphyre.env import IPhyreEnv
from icprl_envs_phyre.iphyre.physics import World, run_plan
from icprl_envs_phyre.iphyre.tasks import GROUPS, load_iphyre_package, load_own, parse_task_file

# The published figures were measured on these games in this order (the same seeds must give the same records).
TEST_ORDER = [
    "direction_v0", "noisy_direction_v0", "support_hinder_v0", "multi_ball_stack_v0", "fill_v3", "noisy_fill_v0",
    "support_direction_v0", "multi_ball_redirect_v0", "angle_v0", "noisy_seesaw_v2", "impulse_pendulum_v5",
    "multi_ball_hole_v4", "impulse_v0", "noisy_impulse_v1", "activated_pendulum_v0", "multi_ball_fill_v1",
    "spring_v0", "noisy_pendulum_v0", "spring_flick_v8", "multi_ball_pendulum_v0",
]
PARAMS = {"block": [[[0, 10], [50, 10]]], "ball": [[25, 0, 5]], "eli": [1, 0], "dynamic": [0, 1]}


@pytest.fixture(scope="module")
def own():
    return load_own()


def test_forty_games_in_four_groups_of_ten_split_train_test(own):
    env = IPhyreEnv()
    assert len(own.games) == 40 and env.tasks.splits == ("train", "test", "all")
    assert {g: sum(x.group == g for x in own.games) for g in GROUPS} == {g: 10 for g in GROUPS}
    train, test, everything = env.task_ids("train"), env.task_ids("test"), env.task_ids("all")
    assert test == TEST_ORDER
    assert train[:4] == ["hinder_v0", "noisy_hinder_v0", "support_hole_v0", "multi_ball_hinder_v1"]
    assert len(train) == 20 and not set(train) & set(test) and sorted(everything) == sorted(train + test)
    assert [own.game(n).group for n in test[:4]] == list(GROUPS)  # round-robin over the groups
    assert all(sum(own.game(n).group == g for n in test) == TEST_PER_GROUP for g in GROUPS)
    with pytest.raises(UnknownSplit, match="iphyre has no split 'validation'; its splits: train, test, all"):
        env.task_ids("validation")
    assert load_own() is own  # the package data is read once per process


def test_the_stored_test_split_is_the_rules_choice(own):
    """The data file's split is what `choose_test` picks from the stored MOCK rates (so a rebuild reproduces it)."""
    assert sorted(own.split_ids()["test"]) == sorted(choose_test(list(own.games)))


def test_solving_plays_are_the_recorded_plans_as_canonical_texts(own):
    env = IPhyreEnv(record_keyframes=False)
    for game in own.games:
        env.reset(options={"task_id": game.name})
        plays = env.solutions(game.name)
        assert len(plays) == len(game.solutions["10"]) >= 3, game.name
        for play, clicks in zip(plays, game.solutions["10"]):
            (text,) = play
            assert env.codec.format(env.codec.parse(text)) == text
            assert env.codec.parse(text).clicks == IPhyreCodec.plan(clicks).clicks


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
            world = World(game.params)
            assert world.eliminate(index) == block


def test_own_schema_round_trips_through_a_task_file(own, tmp_path):
    path = tmp_path / "own.json.gz"
    test = own.split_ids()["test"]
    with gzip.open(path, "wt") as f:
        json.dump({"games": [g.model_dump(mode="json") for g in own.games], "splits": {"test": test}}, f)
    env = IPhyreEnv(task_file=str(path))
    assert env.task_ids("test") == test and env.tasks.splits == ("test", "all")
    assert env.games.game(own.games[0].name) == own.games[0]


def test_task_files_are_validated():
    with pytest.raises(ValueError, match="not an I-PHYRE task file"):
        parse_task_file([1, 2, 3])
    with pytest.raises(ValueError, match="unknown games"):
        parse_task_file({"games": [{"name": "a", "params": PARAMS}], "splits": {"test": ["x"]}})
    with pytest.raises(ValueError, match="at least 1"):
        parse_task_file({"games": []})
    with pytest.raises(ValueError, match="unique"):
        parse_task_file({"games": [{"name": "a", "params": PARAMS}, {"name": "a", "params": PARAMS}]})
    with pytest.raises(ValueError, match="valid tuple"):
        parse_task_file({"schema": "iphyre-reference-v1", "games": {"a": PARAMS}})
    mapping = parse_task_file({"one": PARAMS})
    assert mapping.split_ids() == {"test": ["one"], "all": ["one"]}
    assert mapping.game("one").params.eliminable_blocks == (0,)


@pytest.mark.parametrize(
    "content, message",
    [
        ("[" * 200_000 + "]" * 200_000, "nested too deeply"),
        ("{not json", "not valid JSON"),
        ('{"g": ' + json.dumps({**PARAMS, "eli": [1, 1]}) + "}", "g: balls are always dynamic"),
        ('{"schema": "iphyre-reference-v1", "games": [{"name": "a", "params": ' + json.dumps(PARAMS)
         + ', "runs": {"10": {"solving": [{"actions": [{"time": 1, "index": -1}]}]}}}]}',
         "games.0.runs.10.solving.0.actions.0.index: Input should be greater than or equal to 0"),
        ('{"schema": "iphyre-reference-v1", "games": [{"params": ' + json.dumps(PARAMS) + "}]}", "games.0.name"),
    ],
    ids=["deep nesting", "not JSON", "bad params", "bad recorded plan", "no name"],
)
def test_a_bad_task_file_is_one_line_naming_the_file(tmp_path, content, message):
    path = tmp_path / "games.json"
    path.write_text(content)
    with pytest.raises(TaskFileError) as refused:
        IPhyreEnv(task_file=str(path))
    line = str(refused.value)
    assert line.startswith(f"task file {path}") and message in line and "\n" not in line


def test_variants_are_seeded_and_stay_on_screen(own):
    base = own.games[0].params
    a, b = variant(base, np.random.default_rng(7)), variant(base, np.random.default_rng(7))
    assert a == b and a != base
    for (x1, y1), (x2, y2) in a.block:
        assert 0 <= min(x1, x2) and max(x1, x2) <= 600 and 0 <= min(y1, y2) and max(y1, y2) <= 600
    assert a.eli == base.eli and a.dynamic == base.dynamic and a.joint == base.joint


def test_the_iphyre_packages_games_are_a_task_set_when_it_is_importable(own, monkeypatch):
    games = types.ModuleType("iphyre.games")  # what `iphyre.games` holds: GAMES (names in order) and PARAS
    games.GAMES = [g.name for g in own.games]  # the own games stand in: ten per group, in group order
    games.PARAS = {g.name: g.params.model_dump(mode="json") for g in own.games}
    monkeypatch.setitem(sys.modules, "iphyre", types.ModuleType("iphyre"))
    monkeypatch.setitem(sys.modules, "iphyre.games", games)
    env = IPhyreEnv(task_set="iphyre")
    assert env.tasks.splits == ("test", "all") and len(env.task_ids("test")) == 40
    assert [env.games.game(n).group for n in env.task_ids("test")[:4]] == list(GROUPS)
    assert env.solutions(games.GAMES[0]) == []  # the package records no solutions
    clicks = own.games[0].solutions["10"][0]
    env.reset(options={"task_id": games.GAMES[0]})
    assert env.step(env.codec.format(IPhyreCodec.plan(clicks)))[4]["solved"]


def test_task_set_iphyre_without_the_package_says_what_is_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "iphyre", None)  # makes `import iphyre` fail
    with pytest.raises(RuntimeError, match="needs the iphyre package"):
        load_iphyre_package()
