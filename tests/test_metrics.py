"""S.R.@k, Avg. Att., std over runs and AUCCESS (SPEC §5)."""

import math

import pytest

from icprl_core.metrics import auccess, mean_std, summarize_env
from icprl_core.models import EpisodeRecord


def record(run, task, solved, used, k=3):
    return EpisodeRecord(env="e", task_id=task, run=run, seed=0, policy="p", world_model=None, strategy=None,
                         solved=solved, attempts_used=used, max_attempts=k, attempts=[])


def test_success_rate_at_k_mean_and_sample_std_over_runs():
    records = [record(0, "a", True, 1), record(0, "b", True, 3), record(1, "a", False, 3), record(1, "b", True, 2)]
    s = summarize_env(records)
    assert s.success_rate_at == {"1": pytest.approx(0.25), "2": pytest.approx(0.5), "3": pytest.approx(0.75)}
    assert s.success_rate_at_std["1"] == pytest.approx(math.sqrt(0.125))  # runs 0.5 and 0.0, ddof = 1
    assert s.success_rate_at_std["3"] == pytest.approx(math.sqrt(0.125))
    assert s.avg_attempts == pytest.approx(2.0)
    assert s.episodes == 4 and s.runs == 2


def test_one_run_has_null_std_and_no_solved_episode_has_null_avg_attempts():
    s = summarize_env([record(0, "a", False, 3)])
    assert s.success_rate_at_std == {"1": None, "2": None, "3": None}
    assert s.avg_attempts is None


def test_auccess_weights_are_log_differences_truncated_at_k():
    rates = [0.1, 0.2, 0.4]
    w = [math.log(2), math.log(3 / 2), math.log(4 / 3)]
    assert auccess(rates) == pytest.approx(sum(a * b for a, b in zip(w, rates)) / sum(w))
    assert auccess([1.0] * 10) == pytest.approx(1.0)


def test_mean_std():
    assert mean_std([1.0, 3.0]) == (2.0, pytest.approx(math.sqrt(2)))
