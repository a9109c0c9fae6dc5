"""The data that crosses boundaries between env, policy, world model, strategy, runner and reports.

Everything here is pydantic: actions and configs arrive from untrusted text and files and are validated on the way in;
records go out as JSON lines and summaries.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class Action(BaseModel):
    """Base of every environment's structured action. Frozen, so equal actions hash equal (search dedups on them)."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class PromptPieces(BaseModel):
    """The text an environment contributes to prompts. Templates use `string.Template` `$placeholders`."""

    system: str
    task: str
    action_format: str
    vla_template: str
    wm_template: str


class BenchmarkProtocol(BaseModel):
    """How the benchmark plays an environment (DeepPHY's protocol, SPEC §5)."""

    model_config = ConfigDict(frozen=True)

    name: str
    max_attempts: int = Field(ge=1)
    max_steps_per_attempt: int = Field(default=1, ge=1)
    resets_between_attempts: bool = True
    default_strategy: str = "perturbation"
    prompts: PromptPieces


class Observation(BaseModel):
    """What an agent sees at a decision point: the raw image, the annotated image (grid, ids), a short text state and,
    in multi-step envs, the image the attempt began with."""

    model_config = ConfigDict(arbitrary_types_allowed=True, frozen=True)

    image: np.ndarray
    annotated: np.ndarray
    text: str
    initial: np.ndarray | None = None
    """The scene as the attempt began, for multi-step envs whose live image changes within an attempt."""


class Usage(BaseModel):
    """What model calls spent: tokens in (prompt, `cached` among them: the provider's prompt cache), tokens out
    (completion), `replayed` responses read from a client's own response cache (a resumed or repeated run: paid
    for before, so their tokens are not counted again), and `cost` in USD when the backend was given prices."""

    tokens_in: int = 0
    tokens_out: int = 0
    cached: int = 0
    replayed: int = 0
    cost: float | None = None

    def __add__(self, other: Usage) -> Usage:
        costs = [c for c in (self.cost, other.cost) if c is not None]
        return Usage(
            tokens_in=self.tokens_in + other.tokens_in,
            tokens_out=self.tokens_out + other.tokens_out,
            cached=self.cached + other.cached,
            replayed=self.replayed + other.replayed,
            cost=sum(costs) if costs else None,
        )

    def priced(self, price_in: float | None, price_out: float | None, price_cached: float | None = None) -> Usage:
        """A copy with `cost` from prices in USD per million tokens (cached prompt tokens at `price_cached`, else at
        `price_in`); unchanged when neither price is set."""
        if price_in is None and price_out is None:
            return self
        price_in, price_out = float(price_in or 0.0), float(price_out or 0.0)
        cached_price = price_in if price_cached is None else float(price_cached)
        fresh_in = self.tokens_in - self.cached
        cost = (fresh_in * price_in + self.cached * cached_price + self.tokens_out * price_out) / 1e6
        return self.model_copy(update={"cost": cost})


def total_usage(usages: Iterable[Usage | None]) -> Usage | None:
    """The sum of the usages given, None when none was (models that report no usage: MOCK, the oracle)."""
    found = [u for u in usages if u is not None]
    return sum(found[1:], found[0]) if found else None


class Answer(str):
    """A policy's answer text with the usage of the call that produced it. A policy may return these in place of
    plain strings; the samples of one request sum to the request's usage (a backend that is billed per request puts
    it on the request's first sample)."""

    usage: Usage | None

    def __new__(cls, text: str, usage: Usage | None = None) -> Answer:
        answer = super().__new__(cls, text)
        answer.usage = usage
        return answer


def usage_of(answer: Any) -> Usage | None:
    """The usage an answer or prediction carries, None for a plain string or a model that reports none."""
    return getattr(answer, "usage", None)


def clipped(text: str, limit: int) -> str:
    """The text cut to `limit` characters, saying how many were cut (model text kept in records and pages bounded)."""
    if len(text) <= limit:
        return text
    return text[:limit] + f"\n[… {len(text) - limit} more characters not shown]"


class StepRecord(BaseModel):
    """One action inside an attempt, as the results file keeps it."""

    decision_id: str = ""
    action_text: str
    valid: bool
    error: str | None = None
    solved: bool = False
    progress: float = 0.0
    info: dict[str, Any] = Field(default_factory=dict)
    usage: Usage | None = None
    """The decision's model calls: policy samples and world-model predictions (None when the models report none)."""


class AttemptRecord(BaseModel):
    """One attempt of an episode. `steps` is set for multi-step envs only."""

    index: int
    action_text: str
    valid: bool
    error: str | None = None
    solved: bool = False
    progress: float = 0.0
    outcome: str = ""
    steps: list[StepRecord] | None = None
    search: list[dict[str, Any]] | None = None
    """One record per searched decision: its summary and `per_candidate` (see `icprl_core.agent`)."""
    usage: Usage | None = None
    """The sum of its decisions' usage (None when the models report none)."""


class HistoryEntry(BaseModel):
    """An earlier failed attempt as the policy sees it (the paper's τ_k inside H)."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    attempt: int
    action_text: str
    valid: bool
    error: str | None = None
    solved: bool = False
    progress: float = 0.0
    outcome: str = ""
    keyframes: list[np.ndarray] = Field(default_factory=list)


class DecisionRequest(BaseModel):
    """Everything a policy may use to choose the next action of one episode.

    `decision_id` names the decision in the run (env, task, run, attempt, step; the record's `StepRecord` carries it
    too), so that a trainer can find a rollout's turns without recomputing the runner's seeds. `codec` is the env's
    ActionCodec and `simulator` an `icprl_core.env.Simulator` handle on the live env, there only for oracles (the
    simulator world model); neither is serialized.
    """

    model_config = ConfigDict(arbitrary_types_allowed=True)

    env: str
    task_id: str
    protocol: BenchmarkProtocol
    observation: Observation
    attempt: int
    steps: list[StepRecord] = Field(default_factory=list)
    history: list[HistoryEntry] = Field(default_factory=list)
    seed: int
    decision_id: str = ""
    codec: Any = Field(default=None, exclude=True)
    simulator: Any = Field(default=None, exclude=True)


class WorldModelQuery(BaseModel):
    """One (observation, action) question to a world model, at a sampling temperature."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    request: DecisionRequest
    action_text: str
    temperature: float = 0.0
    seed: int = 0


class Prediction(BaseModel):
    """A world model's answer: p_succ and its natural-language prediction."""

    p_succ: float = Field(ge=0.0, le=1.0)
    text: str = ""
    failed: bool = False
    usage: Usage | None = None


class Score(BaseModel):
    """A scoring strategy's verdict on one action: v for Q, mu_p for the early stop."""

    v: float
    mu_p: float


class SearchConfig(BaseModel):
    """PUCT root-search hyperparameters, defaults from the paper."""

    samples: int = Field(default=32, ge=1)
    budget: int = Field(default=32, ge=1)
    c_puct: float = Field(default=1.5, ge=0.0)
    lambda_puct: float = Field(default=0.25, ge=0.0, le=1.0)
    neighbors: int = Field(default=12, ge=0)
    temperatures: int = Field(default=8, ge=1)
    lambda_lcb: float = Field(default=0.2, ge=0.0)


class AgentConfig(BaseModel):
    """One agent configuration: a bench run evaluates exactly one."""

    policy: str = "mock"
    policy_options: dict[str, Any] = Field(default_factory=dict)
    world_model: str | None = None
    world_model_options: dict[str, Any] = Field(default_factory=dict)
    strategy: str | None = None
    search: SearchConfig = Field(default_factory=SearchConfig)
    history_images: int = Field(default=3, ge=0)


class EpisodeJob(BaseModel):
    """One episode to play: which env and task, which run, with which seed."""

    env: str
    env_options: dict[str, Any] = Field(default_factory=dict)
    task_id: str
    run: int
    seed: int
    attempts: int | None = None


class Timing(BaseModel):
    """Where an episode's time went, in seconds (what the same seed does not reproduce; compare records without it).

    `simulate_s`: resets and steps in the simulator (keyframes drawn by a step included); `render_s`: observations
    drawn for a model; `model_s`: its share of the batched policy and world-model calls; `setup_s`: its share of its
    batch's setup in the worker (finding plugins, building the policy, world model and envs: paid once per worker
    process, so it weighs on short runs); `worker_s`: its share of its batch's time in the worker, setup included;
    `episode_s`: from its first reset to its end (episodes of a batch run in lockstep)."""

    episode_s: float = 0.0
    simulate_s: float = 0.0
    render_s: float = 0.0
    model_s: float = 0.0
    setup_s: float = 0.0
    worker_s: float = 0.0


class EpisodeRecord(BaseModel):
    """One finished episode, one line of `episodes.jsonl`."""

    env: str
    task_id: str
    run: int
    seed: int
    policy: str
    world_model: str | None
    strategy: str | None
    solved: bool
    attempts_used: int
    max_attempts: int
    attempts: list[AttemptRecord]
    timing: Timing = Field(default_factory=Timing)
    error: str | None = None
