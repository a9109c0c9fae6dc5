"""The contracts between the parts (SPEC §3). Each part sees the others only through these."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from icprl_core.models import (
    Action,
    BenchmarkProtocol,
    DecisionRequest,
    EpisodeJob,
    EpisodeRecord,
    HistoryEntry,
    Prediction,
    Score,
    SearchConfig,
    WorldModelQuery,
)


class InvalidAction(ValueError):
    """Model output that is not an action of this environment; the message says what was wrong."""


@runtime_checkable
class ActionCodec(Protocol):
    """Text ↔ action for one environment. Model output is untrusted: parse it, never evaluate it."""

    instructions: str
    epsilon: float

    def parse(self, text: str) -> Action:
        """The action the text names, or `InvalidAction` naming what was wrong. Accepts the JSON form too."""

    def format(self, action: Action) -> str:
        """The canonical text of an action: `format(parse(t))` is the identity search dedups on."""

    def sample(self, rng: np.random.Generator) -> Action:
        """Uniform over the discretized action space."""

    def neighbors(self, action: Action, j: int, rng: np.random.Generator) -> list[Action]:
        """Up to j distinct actions of the perturbation set B_δ(a), all of them when it is smaller."""

    def distance(self, a: Action, b: Action) -> float:
        """d_A, the metric behind B_δ and the curation diversity threshold ε."""

    def mock(self, rng: np.random.Generator, history: Sequence[HistoryEntry]) -> str:
        """One answer of DeepPHY's MOCK agent for this environment (text, possibly unparseable)."""


@runtime_checkable
class EnumerableCodec(Protocol):
    """An ActionCodec that can list its whole discretized space (PHYRE's 512 cells, Pooltool's 27 shots, a Kinetix
    level's or a Cut the Rope scene's actions). Optional: where a codec lists it, curation enumerates solving actions
    from it and the torch policy scores all of it (each up to its own size limit); elsewhere both draw `sample`. A
    codec that reads the live state lists the actions of that state. The conformance kit checks that the list is
    distinct, canonical and holds what `sample` draws."""

    def actions(self) -> list[Action]:
        """Every action of the discretized space, each once, in a fixed order."""


@runtime_checkable
class TaskSet(Protocol):
    """An env's tasks (`icprl_core.tasks.TaskIndex` is the ready one): splits, ids, recorded solving plays."""

    @property
    def splits(self) -> tuple[str, ...]:
        """The split names, `test` among them; every split's ids are unique and in a fixed order."""

    def ids(self, split: str) -> list[str]:
        """The ids of a split in its fixed order, or `UnknownSplit` (a KeyError naming the splits there are)."""

    def solutions(self, task_id: str) -> list[tuple[str, ...]]:
        """Recorded solving plays (action texts from the reset, one per step), possibly none; each one solves."""

    def __contains__(self, task_id: object) -> bool: ...


@runtime_checkable
class Environment(Protocol):
    """A gymnasium Env with the benchmark's additions (see `icprl_core.env.PhysicsEnv`); what the conformance kit
    `icprl_core.testing.check_env_plugin` checks.

    After `reset(options={"task_id": ...})`, `protocol` and `codec` are those of that task: its prompt pieces name the
    task's own action ranges, with no `$placeholder` left but the runner's (`prompting.RUNNER_PLACEHOLDERS`)."""

    protocol: BenchmarkProtocol
    codec: ActionCodec
    tasks: TaskSet

    def task_ids(self, split: str = "test") -> list[str]: ...

    def solutions(self, task_id: str) -> list[tuple[str, ...]]: ...

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]: ...

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]: ...

    def snapshot(self) -> Any: ...

    def restore(self, snapshot: Any) -> None: ...


@runtime_checkable
class Policy(Protocol):
    """Batch-first: one call answers many episodes' decisions, `n` action texts each. A text may be a
    `models.Answer`, a `str` that carries the usage (tokens, cost) of the call that produced it."""

    def propose(self, requests: Sequence[DecisionRequest], n: int) -> list[list[str]]: ...


@runtime_checkable
class WorldModel(Protocol):
    """Batch-first: p_succ and a natural-language prediction for each (observation, action, temperature).

    Optional class attributes: `uses_images = False` (the runner draws nothing for it: observations carry the text
    state and blank images, and no keyframes are drawn) and `uses_temperature = False`
    (its answer does not depend on the temperature, so the agent asks each action once per decision). A prediction
    may carry the usage (tokens, cost) of its call in `Prediction.usage`.
    """

    def predict(self, queries: Sequence[WorldModelQuery]) -> list[Prediction]: ...


@runtime_checkable
class ScoringStrategy(Protocol):
    """Turns world-model predictions about an action into (v, μ_p).

    Two steps so that the agent can batch the queries of all candidates into one world-model call:
    `queries` says which (action text, temperature) pairs it needs, `combine` reads their p_succ back in that order.
    """

    def queries(
        self, codec: ActionCodec, action: Action, config: SearchConfig, rng: np.random.Generator
    ) -> list[tuple[str, float]]: ...

    def combine(self, p_succ: Sequence[float], config: SearchConfig) -> Score: ...


class ExecutorError(RuntimeError):
    """Work an executor could not finish (batches that failed for good); one line naming what failed, after the rest
    of the work is kept. `icprl bench` and `icprl curate` print it and exit non-zero."""


EpisodeBatchFn = Callable[[list[EpisodeJob]], list[EpisodeRecord]]


@runtime_checkable
class Executor(Protocol):
    """Where episodes run. Yields records as batches finish, in any order.

    Built with `workers=W` and the user's `--executor-option`s. Optional: `prepare(needs)` is called before `run` with
    the components the work needs (`{"environments": [...], "policies": [...], "world_models": [...]}`), so that an
    executor spanning machines can refuse, in one ValueError line, a node that cannot run them.
    """

    def run(self, work: EpisodeBatchFn, batches: Iterable[list[EpisodeJob]]) -> Iterator[list[EpisodeRecord]]: ...

    def close(self) -> None: ...


class Annotator(Protocol):
    """Writes the text of a world-model training example (grounding, chain reaction, label)."""

    def annotate(self, example: dict[str, Any]) -> str: ...
