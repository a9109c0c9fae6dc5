"""The paper's metrics (SPEC §5), as small pure functions over episode records.

S.R.@k: share of episodes solved within k attempts, per run, then mean and sample std (ddof = 1) over runs.
Avg. Att.: mean attempts used over all solved episodes of all runs.
AUCCESS@K: Σ_{k≤K} w_k·S.R.@k / Σ_{k≤K} w_k with w_k = ln(k+1) − ln(k) (PHYRE's weights, truncated at K).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from pydantic import BaseModel, Field

from icprl_core.models import Usage, total_usage


TIMES = ("worker_s", "simulate_s", "render_s", "model_s", "setup_s")


class EnvSummary(BaseModel):
    policy: str
    world_model: str | None
    strategy: str | None
    episodes: int
    runs: int
    success_rate_at: dict[str, float]
    success_rate_at_std: dict[str, float | None]
    avg_attempts: float | None
    auccess: float | None
    errors: int = 0
    timing: dict[str, float] = {}
    """Seconds summed over the episodes (`models.Timing`: worker, simulate, render, model, setup) and, from `icprl bench`,
    `wall_s`: the invocation's elapsed time until the env's last episode finished."""
    usage: Usage = Field(default_factory=Usage)
    """Tokens, replayed responses and cost summed over the episodes' attempts (zero when the models report none)."""
    models: dict[str, str] = {}
    """From `icprl bench`: the `model` option of the policy and of the world model where one was given (`gpt-4o`, the
    torch world model's `all`), so that two agents of one backend read apart in tables and plots."""


def success_rate_at(records: Sequence[Any], max_attempts: int) -> list[float]:
    """S.R.@k for k = 1..K over one run's episodes."""
    if not records:
        return [0.0] * max_attempts
    return [sum(1 for r in records if r.solved and r.attempts_used <= k) / len(records) for k in range(1, max_attempts + 1)]


def last_attempt(rates: Mapping[str, float]) -> int:
    """K, the last attempt a summary's `success_rate_at` (keyed "1".."K") reports."""
    return max(int(k) for k in rates)


def auccess(rates: Sequence[float]) -> float:
    weights = [math.log(k + 1) - math.log(k) for k in range(1, len(rates) + 1)]
    return sum(w * r for w, r in zip(weights, rates)) / sum(weights)


def mean_std(values: Sequence[float]) -> tuple[float, float | None]:
    """Mean and sample standard deviation (None for fewer than two values)."""
    mean = sum(values) / len(values)
    if len(values) < 2:
        return mean, None
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def average_attempts(records: Iterable[Any]) -> float | None:
    solved = [r.attempts_used for r in records if r.solved]
    return sum(solved) / len(solved) if solved else None


def summarize_env(records: Sequence[Any]) -> EnvSummary:
    """The summary of one env's episodes (all runs of one agent configuration)."""
    first = records[0]
    max_attempts = max(r.max_attempts for r in records)
    by_run: dict[int, list[Any]] = defaultdict(list)
    for r in records:
        by_run[r.run].append(r)
    per_run = [success_rate_at(rs, max_attempts) for _, rs in sorted(by_run.items())]
    rates, stds = {}, {}
    for k in range(1, max_attempts + 1):
        rates[str(k)], stds[str(k)] = mean_std([run[k - 1] for run in per_run])
    return EnvSummary(
        policy=first.policy,
        world_model=first.world_model,
        strategy=first.strategy,
        episodes=len(records),
        runs=len(by_run),
        success_rate_at=rates,
        success_rate_at_std=stds,
        avg_attempts=average_attempts(records),
        auccess=auccess([rates[str(k)] for k in range(1, max_attempts + 1)]),
        errors=sum(1 for r in records if r.error),
        timing={key: sum(getattr(r.timing, key) for r in records) for key in TIMES},
        usage=total_usage(a.usage for r in records for a in r.attempts) or Usage(),
    )


def summarize(records: Iterable[Any]) -> dict[str, EnvSummary]:
    by_env: dict[str, list[Any]] = defaultdict(list)
    for r in records:
        by_env[r.env].append(r)
    return {env: summarize_env(rs) for env, rs in sorted(by_env.items())}
