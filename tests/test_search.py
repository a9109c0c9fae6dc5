"""PUCT root search against hand-computed sequences (SPEC §4)."""

import pytest

from icprl_core.search import candidates_from_samples, puct_search, puct_select


def fixed(values):
    return lambda i, k: (values[i], values[i])


def test_candidates_are_ordered_by_count_then_first_appearance_and_prior_sums_to_one():
    found = candidates_from_samples(["b", "a", None, "a", "b", "c"])
    assert found.actions == ["b", "a", "c"]
    assert found.prior == [0.4, 0.4, 0.2]  # divided by the 5 parseable samples
    assert candidates_from_samples([None, None]).actions == []


def test_selection_sequence_and_same_pick_stop_by_hand():
    # t1: all U = 0 -> a0 (tie, first).  t2: a0 0.475 > a1 0.45 > a2 0.3.
    # t3: a1 0.636 > a0 0.454 > a2 0.424.  t4: a1 0.990.  t5: a1 again -> third in a row, stop before scoring.
    result = puct_search([0.5, 0.3, 0.2], fixed([0.1, 0.6, 0.3]), budget=10, c_puct=1.5)
    assert result.picks == [0, 0, 1, 1, 1]
    assert result.stop == "same_pick"
    assert result.n == [2, 2, 0]
    assert result.q == pytest.approx([0.1, 0.6, 0.0])
    assert result.chosen == 1


def test_budget_stop():
    result = puct_search([0.5, 0.3, 0.2], fixed([0.1, 0.6, 0.3]), budget=2, c_puct=1.5)
    assert result.picks == [0, 0] and result.stop == "budget" and result.n == [2, 0, 0]


def test_success_stop_after_the_update():
    calls = []

    def score(i, k):
        calls.append((i, k))
        return 0.7, 0.85

    result = puct_search([0.6, 0.4], score, budget=32, c_puct=1.5)
    assert calls == [(0, 0)] and result.stop == "success" and result.q[0] == pytest.approx(0.7)


def test_mu_exactly_point_eight_does_not_stop():
    result = puct_search([1.0], lambda i, k: (0.8, 0.8), budget=5, c_puct=1.5)
    assert result.stop == "same_pick" and result.n == [2]


def test_running_mean_uses_the_kth_score():
    scores = {0: 0.2, 1: 0.6}
    result = puct_search([1.0], lambda i, k: (scores[k], 0.0), budget=2, c_puct=1.5)
    assert result.q == [pytest.approx(0.4)] and result.n == [2]


def test_ties_break_by_candidate_order_in_selection_and_final_choice():
    assert puct_select([0.0, 0.0], [0, 0], [0.5, 0.5], 1.5) == 0
    result = puct_search([0.5, 0.5], fixed([0.3, 0.3]), budget=4, c_puct=1.5)
    assert result.picks[:2] == [0, 1]
    assert result.chosen == 0


def test_final_choice_ignores_unscored_candidates_when_every_score_is_negative():
    result = puct_search([0.6, 0.4], fixed([-0.1, -0.1]), budget=1, c_puct=1.5)
    assert result.n == [1, 0] and result.chosen == 0


def test_needs_a_candidate():
    with pytest.raises(ValueError):
        puct_search([], fixed([]), budget=3, c_puct=1.5)
