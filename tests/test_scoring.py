"""The perturbation and LCB scoring strategies against hand-computed values."""

import numpy as np
import pytest
from icprl_testenv.env import Toss, TossCodec

from icprl_core.builtins.scoring import LCBStrategy, PerturbationStrategy
from icprl_core.models import SearchConfig


def test_perturbation_mixes_success_and_neighbor_stability():
    score = PerturbationStrategy().combine([0.8, 0.2, 0.4, 0.6], SearchConfig(lambda_puct=0.25))
    assert score.v == pytest.approx(0.75 * 0.8 + 0.25 * 0.4)
    assert score.mu_p == pytest.approx(0.8)


def test_perturbation_queries_the_action_then_up_to_j_neighbors_greedily():
    codec, action = TossCodec(), Toss(angle=45, power=3)
    queries = PerturbationStrategy().queries(codec, action, SearchConfig(neighbors=5), np.random.default_rng(0))
    assert queries[0] == ("Angle: 45, Power: 3", 0.0)
    assert len(queries) == 6 and len({q for q, _ in queries}) == 6
    assert all(t == 0.0 for _, t in queries)
    everything = PerturbationStrategy().queries(codec, action, SearchConfig(neighbors=12), np.random.default_rng(0))
    assert len(everything) == 1 + 8  # the whole neighborhood when it is smaller than J


def test_lcb_is_mean_minus_lambda_population_std():
    p = [0.2, 0.4, 0.6, 0.8]
    score = LCBStrategy().combine(p, SearchConfig(lambda_lcb=0.2))
    assert score.mu_p == pytest.approx(0.5)
    assert score.v == pytest.approx(0.5 - 0.2 * np.std(p))


def test_lcb_draws_k_temperatures_in_range():
    queries = LCBStrategy().queries(TossCodec(), Toss(angle=30, power=2), SearchConfig(temperatures=8),
                                    np.random.default_rng(1))
    assert len(queries) == 8
    assert all(text == "Angle: 30, Power: 2" and 0.1 <= t <= 1.0 for text, t in queries)
    assert len({t for _, t in queries}) == 8
