"""The solver and the task-set builder: solutions that replay, budgets that are counts, a seeded generator."""

import pytest

from icprl_envs_cutrope import build_tasks
from icprl_envs_cutrope.codec import CutRopeAction
from icprl_envs_cutrope.levels import Level
from icprl_envs_cutrope.solver import replay, solve
from icprl_envs_cutrope.tasks import read_task_set

SWING = Level.model_validate(  # the candy swings from the right; Om Nom waits below on the left
    {"id": "swing", "candy": {"x": 270, "y": 120}, "om_nom": {"x": 60, "y": 400}, "pins": [{"x": 160, "y": 60}]}
)


def test_solver_finds_a_timed_cut_that_replays():
    solution = solve(SWING)
    assert solution is not None and len(solution) <= 10
    assert solution[0].name == "sleep"  # cutting at once drops the candy on the right: it has to wait for the swing
    assert solution[-1] == CutRopeAction(name="cut_pin", id=1)
    assert replay(SWING, solution).state.status == "eaten"
    assert replay(SWING, []).state.status == "running"  # nothing happens by itself here


def test_solver_gives_up_within_its_budget():
    assert solve(SWING, max_sims=0) is None


def test_a_candidate_is_the_same_every_time():
    first = build_tasks.candidate(1, 0)
    assert first is not None and first == build_tasks.candidate(1, 0)
    level = Level.model_validate(first["level"])
    assert not build_tasks.waits_to_win(level)
    assert 0.0 <= first["mock"] <= build_tasks.MAX_MOCK


def test_tiered_choice_deals_levels_into_boxes_of_rising_difficulty():
    rates = {(f, k): ((7 * k + f) % 41) / 100 for f in build_tasks.FAMILIES for k in range(60)}  # 0 to 0.40
    pool = [{"family": f, "k": k, "level": {"id": f"cand-{f}-{k}", "box": f}} for f, k in rates]
    unsolved = {(1, 0), (2, 3)}
    lengths = {key: 1 + key[1] % 4 for key in rates}

    def solved(c):
        key = (c["family"], c["k"])
        return None if key in unsolved else ["[cut_pin(id=1)]"] * lengths[key]

    chosen = build_tasks.tiered_choice(pool, solved, lambda c: rates[(c["family"], c["k"])])
    assert chosen == build_tasks.tiered_choice(pool, solved, lambda c: rates[(c["family"], c["k"])])
    boxes = {b: [c for c in chosen if c["box"] == b] for b in build_tasks.BOX_SIZES}
    assert {b: len(cs) for b, cs in boxes.items()} == build_tasks.BOX_SIZES
    assert not {(c["family"], c["k"]) for c in chosen} & unsolved
    for b, cs in boxes.items():
        assert [c["level"]["id"] for c in cs] == [f"box{b}-{n:02d}" for n in range(1, len(cs) + 1)]
        assert all(c["level"]["box"] == b for c in cs)
        mean = sum(c["rate"] for c in cs) / len(cs)
        assert mean == pytest.approx(build_tasks.BOX_TARGETS[b], abs=0.01)
        order = [(-c["rate"], len(c["solution"])) for c in cs]
        assert order == sorted(order)  # easiest first inside a box too
        if b > 1:
            assert min(c["rate"] for c in boxes[b - 1]) >= max(c["rate"] for c in cs)


def test_train_levels_are_remade_as_shipped_on_other_seeds_than_the_test_levels():
    shipped = read_task_set()
    levels, solutions = build_tasks.train_levels(shipped.levels, per_family=1, max_candidates=100)
    assert [level.id for level in levels] == [f"train{f}-01" for f in build_tasks.FAMILIES]
    by_id = {level.id: level for level in shipped.train_levels}
    assert all(level == by_id[level.id] for level in levels)
    recorded = {s.level_id: s for s in shipped.solutions}
    assert all(solution == recorded[solution.level_id] for solution in solutions)
    assert build_tasks.TRAIN_SEED != build_tasks.SEED
    with pytest.raises(RuntimeError, match="family 1: 0 train levels in 0 candidates"):
        build_tasks.train_levels(shipped.levels, per_family=1, max_candidates=0)


def test_a_validation_set_keeps_the_last_train_levels_of_each_family_and_their_solutions():
    shipped = read_task_set()
    held = build_tasks.validation_set(shipped, last=2)
    assert held.levels == shipped.levels
    assert [level.id for level in held.train_levels] == [
        f"train{f}-{n:02d}" for f in build_tasks.FAMILIES for n in (build_tasks.TRAIN_PER_FAMILY - 1,
                                                                     build_tasks.TRAIN_PER_FAMILY)]
    kept = {s.level_id for s in held.solutions}
    assert {level.id for level in held.levels + held.train_levels} == kept
    with pytest.raises(ValueError, match="at least 1 level per family"):
        build_tasks.validation_set(shipped, last=0)
