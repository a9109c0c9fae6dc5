"""The solver and the task-set builder: solutions that replay, budgets that are counts, a seeded generator."""

import pytest

from icprl_envs_cutrope import build_tasks
from icprl_envs_cutrope.codec import CutRopeAction
from icprl_envs_cutrope.levels import Level
from icprl_envs_cutrope.solver import replay, solve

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


def test_choose_moves_the_mean_mock_rate_to_the_target():
    pool = {b: [{"box": b, "k": k, "mock": (k % 10) / 10} for k in range(3 * n)]
            for b, n in build_tasks.BOX_SIZES.items()}
    chosen = build_tasks.choose(pool, 0.11)
    assert {b: len(cs) for b, cs in chosen.items()} == build_tasks.BOX_SIZES
    mean = sum(c["mock"] for cs in chosen.values() for c in cs) / sum(build_tasks.BOX_SIZES.values())
    assert mean == pytest.approx(0.11, abs=0.006)
