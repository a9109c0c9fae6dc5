"""Root-node PUCT search (paper, Algorithm "Inference with Root-Node Search"; SPEC §4). Pure: no env, no model.

Candidates A come from S policy samples canonicalized by the codec; P(a) = count(a) / S_valid; A is ordered by
descending count, ties by first appearance, and every argmax breaks ties by that order. For t = 1..B:

    a_t = argmax_a  Q(a) + c_PUCT · P(a) · sqrt(Σ_b N(b)) / (1 + N(a))

stop before scoring when the same action is picked a third time in a row; score a_t → (v, μ_p);
Q(a_t) ← (Q(a_t)·N(a_t) + v) / (N(a_t) + 1); N(a_t) += 1; stop when μ_p > 0.8. Execute argmax Q over scored actions.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field

SAME_PICK_STOP = 3
SUCCESS_STOP = 0.8


@dataclass(frozen=True)
class Candidates:
    """The unique canonical actions, in search order, with their frequency prior."""

    actions: list[str]
    prior: list[float]


def candidates_from_samples(canonical: Sequence[str | None]) -> Candidates:
    """Unique set and prior from canonicalized samples (None marks an unparseable sample, which is dropped)."""
    valid = [a for a in canonical if a is not None]
    if not valid:
        return Candidates([], [])
    counts = Counter(valid)
    first_seen = {a: i for i, a in reversed(list(enumerate(valid)))}
    order = sorted(counts, key=lambda a: (-counts[a], first_seen[a]))
    return Candidates(order, [counts[a] / len(valid) for a in order])


@dataclass
class SearchResult:
    chosen: int
    q: list[float]
    n: list[int]
    picks: list[int] = field(default_factory=list)
    stop: str = "budget"


def puct_select(q: Sequence[float], n: Sequence[int], prior: Sequence[float], c_puct: float) -> int:
    """argmax of the PUCT criterion; the first index wins ties."""
    sqrt_total = math.sqrt(sum(n))
    best, best_value = 0, -math.inf
    for i, (qi, ni, pi) in enumerate(zip(q, n, prior)):
        value = qi + c_puct * pi * sqrt_total / (1 + ni)
        if value > best_value:
            best, best_value = i, value
    return best


PuctSteps = Generator[tuple[int, int], tuple[float, float], SearchResult]


def puct_steps(prior: Sequence[float], budget: int, c_puct: float) -> PuctSteps:
    """The search as the paper gives it, one loop: yields `(i, k)`, the k-th scoring (k = 0, 1, ...) of candidate i,
    and is sent back its `(v, μ_p)`; returns the result. The caller decides how scores are computed (and batched)."""
    if not prior:
        raise ValueError("puct_search needs at least one candidate")
    q = [0.0] * len(prior)
    n = [0] * len(prior)
    result = SearchResult(chosen=0, q=q, n=n)
    same = 0
    for _ in range(budget):
        pick = puct_select(q, n, prior, c_puct)
        same = same + 1 if result.picks and result.picks[-1] == pick else 1
        result.picks.append(pick)
        if same >= SAME_PICK_STOP:
            result.stop = "same_pick"
            break
        v, mu_p = yield pick, n[pick]
        q[pick] = (q[pick] * n[pick] + v) / (n[pick] + 1)
        n[pick] += 1
        if mu_p > SUCCESS_STOP:
            result.stop = "success"
            break
    scored = [i for i in range(len(prior)) if n[i] > 0]
    result.chosen = max(scored, key=lambda i: (q[i], -i)) if scored else 0
    return result


def puct_search(
    prior: Sequence[float],
    score: Callable[[int, int], tuple[float, float]],
    budget: int,
    c_puct: float,
) -> SearchResult:
    """Run the search with a score function: `score(i, k)` returns (v, μ_p) for the k-th scoring of candidate i."""
    steps = puct_steps(prior, budget, c_puct)
    try:
        need = next(steps)
        while True:
            need = steps.send(score(*need))
    except StopIteration as done:
        return done.value
