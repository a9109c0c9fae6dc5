"""The ICPRL agent at one decision point: policy-only, or policy samples + world-model-scored PUCT root search.

A decision is a generator that yields model calls (`PolicyCall`, `ModelCall`) and receives their replies, so that the
runner can batch the calls of many episodes into one model call (batch-first policies and world models). Its usage
is the sum of what its replies carry (`models.usage_of`: policy samples and world-model predictions).

A searched decision's record (`Decision.search`) is its summary (candidates, valid_samples, chosen_q, iterations, stop,
world_model_queries, world_model_failures) and `per_candidate`, one entry per candidate in search order: its canonical
`action`, `prior` P(a), `visits` N(a), `q` Q(a), `chosen`, and the world model's `p_succ` and `prediction` text for
the candidate's own action text (its first such query: temperature 0 for `perturbation`, the first τ for `lcb`; null
when the world model was never asked about that exact text), the text cut at PREDICTION_CHARS.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from icprl_core.models import (
    DecisionRequest,
    Prediction,
    SearchConfig,
    Usage,
    WorldModelQuery,
    clipped,
    total_usage,
    usage_of,
)
from icprl_core.protocols import InvalidAction, ScoringStrategy
from icprl_core.search import Candidates, SearchResult, candidates_from_samples, puct_steps
from icprl_core.seeds import derive_seed

PREDICTION_CHARS = 2_000  # of a world model's prediction text kept per candidate in the record


@dataclass
class PolicyCall:
    request: DecisionRequest
    n: int


@dataclass
class ModelCall:
    queries: list[WorldModelQuery]


@dataclass
class Decision:
    text: str
    search: dict[str, Any] | None = None
    usage: Usage | None = None


Call = PolicyCall | ModelCall
DecisionGen = Generator[Call, Any, Decision]


def canonical(codec: Any, text: str) -> str | None:
    """The canonical text of a sample, or None when it does not parse."""
    try:
        return codec.format(codec.parse(text))
    except (InvalidAction, ValueError):
        return None


@dataclass
class Agent:
    """Composes a policy with an optional world model and scoring strategy (the paper's "Policy Only" and "Full")."""

    strategy: ScoringStrategy | None = None  # None: policy only
    config: SearchConfig = field(default_factory=SearchConfig)
    world_model_uses_temperature: bool = True  # False: queries that differ only in temperature are one query

    def decide(self, request: DecisionRequest) -> DecisionGen:
        if self.strategy is None:
            samples = yield PolicyCall(request, 1)
            return Decision(samples[0], usage=total_usage(map(usage_of, samples)))
        samples = yield PolicyCall(request, self.config.samples)
        spent: list[Usage | None] = [usage_of(s) for s in samples]
        decision = yield from self._search(request, samples, spent)
        decision.usage = total_usage(spent)
        return decision

    def _search(self, request: DecisionRequest, samples: list[str], spent: list[Usage | None]) -> DecisionGen:
        codec, config, strategy = request.codec, self.config, self.strategy
        parsed = [canonical(codec, s) for s in samples]  # each sample parsed once
        found = candidates_from_samples(parsed)
        if not found.actions:
            return Decision(samples[0], {"stop": "no_valid_sample", "samples": len(samples)})
        actions = [codec.parse(text) for text in found.actions]
        plans: dict[tuple[int, int], list[tuple[str, float]]] = {}
        cache: dict[tuple[str, float], Prediction] = {}
        failures: list[tuple[str, float]] = []  # unusable world-model replies (scored neutrally by the backend)

        def plan(i: int, k: int) -> list[tuple[str, float]]:
            if (i, k) not in plans:
                rng = np.random.default_rng(derive_seed(request.seed, "score", i, k))
                plans[(i, k)] = strategy.queries(codec, actions[i], config, rng)
            return plans[(i, k)]

        # The first scoring of every candidate goes to the world model in one batch (candidates and neighbors together);
        # a candidate scored again (stochastic strategies draw new queries) is asked when the search wants it.
        yield from self._fetch(request, [q for i in range(len(actions)) for q in plan(i, 0)], cache, failures, spent)
        steps = puct_steps(found.prior, config.budget, config.c_puct)
        try:
            i, k = next(steps)
            while True:
                yield from self._fetch(request, plan(i, k), cache, failures, spent)
                i, k = steps.send(self._combine(plan(i, k), cache))
        except StopIteration as done:
            result = done.value
        return Decision(
            found.actions[result.chosen],
            {
                "candidates": len(found.actions),
                "valid_samples": sum(1 for text in parsed if text is not None),
                "chosen_q": result.q[result.chosen],
                "iterations": len(result.picks),
                "stop": result.stop,
                "world_model_queries": len(cache),
                "world_model_failures": len(failures),
                "per_candidate": self._per_candidate(found, result, [plan(i, 0) for i in range(len(actions))], cache),
            },
        )

    def _per_candidate(
        self,
        found: Candidates,
        result: SearchResult,
        first_plans: list[list[tuple[str, float]]],
        cache: dict[tuple[str, float], Prediction],
    ) -> list[dict[str, Any]]:
        """The candidates as the record keeps them (module docstring): prior, visits, Q, chosen, and what the world
        model said about each candidate's own action text."""
        rows = []
        for i, text in enumerate(found.actions):
            # its own query in its first plan, else any query of that exact text (as another candidate's neighbor)
            own = [self._key(q) for q in first_plans[i] if q[0] == text] + [q for q in cache if q[0] == text]
            said = next((cache[key] for key in own if key in cache), None)
            row = {
                "action": text,
                "prior": found.prior[i],
                "visits": result.n[i],
                "q": result.q[i],
                "chosen": i == result.chosen,
                "p_succ": None if said is None else float(said.p_succ),
                "prediction": None if said is None else clipped(said.text, PREDICTION_CHARS),
            }
            if said is not None and said.failed:
                row["failed"] = True  # an unusable reply, scored neutrally by the backend
            rows.append(row)
        return rows

    def _key(self, query: tuple[str, float]) -> tuple[str, float]:
        """The cache key of a query: a world model blind to temperature is asked (text, 0.0) once for every τ."""
        return query if self.world_model_uses_temperature else (query[0], 0.0)

    def _combine(
        self, queries: list[tuple[str, float]], cache: dict[tuple[str, float], Prediction]
    ) -> tuple[float, float]:
        score = self.strategy.combine([float(cache[self._key(q)].p_succ) for q in queries], self.config)
        return score.v, score.mu_p

    def _fetch(
        self,
        request: DecisionRequest,
        queries: list[tuple[str, float]],
        cache: dict[tuple[str, float], Prediction],
        failures: list[tuple[str, float]],
        spent: list[Usage | None],
    ) -> Generator[Call, Any, None]:
        """Ask the world model for the queries not answered yet in this decision (repeated queries are not recomputed);
        their usage goes to `spent`."""
        todo = list(dict.fromkeys(key for key in map(self._key, queries) if key not in cache))
        if not todo:
            return
        calls = [
            WorldModelQuery(request=request, action_text=text, temperature=t, seed=derive_seed(request.seed, text, t))
            for text, t in todo
        ]
        predictions: list[Prediction] = yield ModelCall(calls)
        for query, prediction in zip(todo, predictions):
            cache[query] = prediction
            spent.append(usage_of(prediction))
            if prediction.failed:
                failures.append(query)
