"""The paper's two scoring strategies (SPEC §4), as built-in plugins.

perturbation (Strategy 1; stable physics): p_succ = M(o, a); p_stab = mean_j M(o, a'_j) over J neighbors from B_δ(a);
    v = (1 − λ_PUCT)·p_succ + λ_PUCT·p_stab;  μ_p = p_succ.
lcb (Strategy 2; chaotic physics): p_j = M(o, a; τ_j) for K temperatures τ_j ~ U[0.1, 1.0];
    μ_p = mean p_j;  σ_p = population std;  v = μ_p − λ_LCB·σ_p.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from icprl_core import hookimpl
from icprl_core.models import Action, Score, SearchConfig
from icprl_core.protocols import ActionCodec

GREEDY_TEMPERATURE = 0.0
LCB_TEMPERATURE_RANGE = (0.1, 1.0)


class PerturbationStrategy:
    """Action-space perturbation: reward actions whose neighbors also succeed."""

    def queries(
        self, codec: ActionCodec, action: Action, config: SearchConfig, rng: np.random.Generator
    ) -> list[tuple[str, float]]:
        neighbors = codec.neighbors(action, config.neighbors, rng) if config.neighbors else []
        texts = [codec.format(action)] + [codec.format(a) for a in neighbors]
        return [(text, GREEDY_TEMPERATURE) for text in texts]

    def combine(self, p_succ: Sequence[float], config: SearchConfig) -> Score:
        p_action, *p_neighbors = p_succ
        p_stab = float(np.mean(p_neighbors)) if p_neighbors else p_action
        v = (1.0 - config.lambda_puct) * p_action + config.lambda_puct * p_stab
        return Score(v=v, mu_p=p_action)


class LCBStrategy:
    """Model confidence: penalize actions whose predicted success varies with the sampling temperature."""

    def queries(
        self, codec: ActionCodec, action: Action, config: SearchConfig, rng: np.random.Generator
    ) -> list[tuple[str, float]]:
        text = codec.format(action)
        temperatures = rng.uniform(*LCB_TEMPERATURE_RANGE, size=config.temperatures)
        return [(text, float(t)) for t in temperatures]

    def combine(self, p_succ: Sequence[float], config: SearchConfig) -> Score:
        p = np.asarray(p_succ, dtype=float)
        mu, sigma = float(p.mean()), float(p.std())
        return Score(v=mu - config.lambda_lcb * sigma, mu_p=mu)


@hookimpl
def icprl_register_scoring_strategies(register):
    register("perturbation", PerturbationStrategy)
    register("lcb", LCBStrategy)
