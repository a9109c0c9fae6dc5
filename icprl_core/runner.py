"""The episode runner (SPEC §5): attempts, steps inside an attempt, the in-context history, and lockstep batching.

`play_episode` is a generator: it yields the agent's model calls and returns the `EpisodeRecord`. `drive` advances
many episodes together so that their policy calls share one `propose` and their world-model queries one `predict`.
`run_batch` is what an executor runs in a worker: it builds the components once per process and plays a batch.
"""

from __future__ import annotations

import time
import traceback
from collections import defaultdict
from collections.abc import Generator, Iterator
from contextlib import contextmanager
from typing import Any

from icprl_core.env import BLANK_IMAGE, Simulator, act, start
from icprl_core.agent import Agent, ModelCall, PolicyCall
from icprl_core.models import (
    AgentConfig,
    AttemptRecord,
    DecisionRequest,
    EpisodeJob,
    EpisodeRecord,
    HistoryEntry,
    Observation,
    StepRecord,
    Timing,
    total_usage,
)
from icprl_core.plugins import registry
from icprl_core.seeds import derive_seed

EpisodeGen = Generator[Any, Any, EpisodeRecord]


def outcome_text(info: dict[str, Any]) -> str:
    """One line for the history: what happened and how it ended."""
    if not info["valid"]:
        return f"Invalid action: {info['error']}"
    events = " ".join(str(e) for e in info.get("events", []))
    verdict = "Solved." if info["solved"] else f"Failed (progress {info['progress']:.2f})."
    return f"{events} {verdict}".strip()


def _json_safe(info: dict[str, Any]) -> dict[str, Any]:
    skip = {"valid", "error", "solved", "progress", "keyframes", "action_text", "events"}
    return {k: v for k, v in info.items() if k not in skip and isinstance(v, (str, int, float, bool, list, dict, type(None)))}


def play_episode(
    env: Any, job: EpisodeJob, agent: Agent, config: AgentConfig, with_observation: bool = True
) -> EpisodeGen:
    """Play one episode of up to K attempts; yields model calls, returns the record (its `timing` without the model
    calls, which `drive` adds). `config` names the agent in the record (its strategy as resolved for this env) and
    says how many attempts' keyframes the history keeps."""
    started = time.perf_counter()
    timing = Timing()
    with timed(timing, "simulate_s"):
        start(env, job.task_id, job.seed)
    protocol = env.protocol  # read after the reset: an env may fit it to the task (Angry Birds: a step per bird)
    max_attempts = min(job.attempts or protocol.max_attempts, protocol.max_attempts)
    history: list[HistoryEntry] = []
    attempts: list[AttemptRecord] = []
    game_over = False
    for k in range(1, max_attempts + 1):
        if k > 1 and protocol.resets_between_attempts:
            with timed(timing, "simulate_s"):
                start(env, job.task_id, job.seed)
        steps: list[StepRecord] = []
        searches: list[dict[str, Any]] = []
        keyframes: list[Any] = []
        info: dict[str, Any] = {}
        for s in range(protocol.max_steps_per_attempt):
            with timed(timing, "render_s"):
                observation = env.observation if with_observation else text_only(env)
            request = DecisionRequest(
                env=job.env,
                task_id=job.task_id,
                protocol=protocol,
                observation=observation,
                attempt=k,
                steps=list(steps),
                history=list(history),
                seed=derive_seed(job.seed, "decision", k, s),
                decision_id=decision_id(job, k, s),
                codec=env.codec,
                simulator=Simulator(env),
            )
            decision = yield from agent.decide(request)
            with timed(timing, "simulate_s"):
                _, terminated, truncated, info = act(env, decision.text)
            steps.append(
                StepRecord(
                    decision_id=request.decision_id,
                    action_text=info["action_text"],
                    valid=info["valid"],
                    error=info["error"],
                    solved=info["solved"],
                    progress=info["progress"],
                    info=_json_safe(info),
                    usage=decision.usage,
                )
            )
            if decision.search is not None:
                searches.append(decision.search)
            keyframes = info.get("keyframes") or keyframes
            if terminated or truncated:
                game_over = not protocol.resets_between_attempts
                break
        solved = bool(steps and steps[-1].solved)
        invalid = [st for st in steps if not st.valid]
        multi = protocol.max_steps_per_attempt > 1
        attempt = AttemptRecord(
            index=k,
            action_text="\n".join(st.action_text for st in steps) if multi else steps[0].action_text,
            valid=not invalid,
            error=invalid[0].error if invalid else None,
            solved=solved,
            progress=steps[-1].progress if steps else 0.0,
            outcome=outcome_text(info),
            steps=steps if multi else None,
            search=searches or None,
            usage=total_usage(st.usage for st in steps),
        )
        attempts.append(attempt)
        if solved or game_over:
            break
        history.append(
            HistoryEntry(
                attempt=k,
                keyframes=list(keyframes),
                **attempt.model_dump(include={"action_text", "valid", "error", "solved", "progress", "outcome"}),
            )
        )
        for i in range(max(0, len(history) - config.history_images)):
            if history[i].keyframes:  # keyframes of the last few attempts only; copies, as requests hold the old ones
                history[i] = history[i].model_copy(update={"keyframes": []})
    timing.episode_s = time.perf_counter() - started
    return episode_record(job, config, max_attempts, attempts, timing=timing)


def decision_id(job: EpisodeJob, attempt: int, step: int) -> str:
    """The decision's name in a run: unique over envs, tasks, runs, attempts and steps."""
    return f"{job.env}/{job.task_id}/run{job.run}/attempt{attempt}/step{step + 1}"


@contextmanager
def timed(timing: Timing, field: str) -> Iterator[None]:
    """Add the block's wall time to one field of `timing`."""
    began = time.perf_counter()
    try:
        yield
    finally:
        setattr(timing, field, getattr(timing, field) + time.perf_counter() - began)


def episode_record(
    job: EpisodeJob, config: AgentConfig, max_attempts: int, attempts: list[AttemptRecord], **extra: Any
) -> EpisodeRecord:
    return EpisodeRecord(
        env=job.env,
        task_id=job.task_id,
        run=job.run,
        seed=job.seed,
        policy=config.policy,
        world_model=config.world_model,
        strategy=config.strategy,
        solved=any(a.solved for a in attempts),
        attempts_used=len(attempts),
        max_attempts=max_attempts,
        attempts=attempts,
        **extra,
    )


def text_only(env: Any) -> Observation:
    """The observation for models that declare `uses_images = False` (MOCK, the oracle): the text state, blank images,
    nothing drawn (an env that is not a PhysicsEnv may have to draw)."""
    observation = getattr(env, "text_observation", None)  # a property: built once (hasattr would build it twice)
    if observation is not None:
        return observation
    return env.observation.model_copy(update={"image": BLANK_IMAGE, "annotated": BLANK_IMAGE, "initial": None})


def drive(episodes: list[EpisodeGen], policy: Any, world_model: Any | None) -> list[EpisodeRecord | BaseException]:
    """Advance episodes in lockstep, batching their calls; an episode that raises is returned as its exception."""
    results: list[EpisodeRecord | BaseException | None] = [None] * len(episodes)
    pending: dict[int, Any] = {}
    model_s = [0.0] * len(episodes)  # each episode's share of the batched calls it was part of

    def advance(i: int, reply: Any) -> None:
        try:
            pending[i] = episodes[i].send(reply)
        except StopIteration as stop:
            results[i] = stop.value
            results[i].timing.model_s = model_s[i]
        except Exception as exc:  # one episode's failure must not lose the others
            exc.add_note(traceback.format_exc(limit=6))
            results[i] = exc

    for i in range(len(episodes)):
        advance(i, None)
    while pending:
        pending_now = dict(pending)
        pending.clear()
        by_n: dict[int, list[int]] = defaultdict(list)
        model: list[int] = []
        for i, call in pending_now.items():
            if isinstance(call, PolicyCall):
                by_n[call.n].append(i)
            elif isinstance(call, ModelCall):
                model.append(i)
        replies: dict[int, Any] = {}
        for n, ids in by_n.items():
            _answer(ids, lambda: policy.propose([pending_now[i].request for i in ids], n), replies, results, model_s)
        if model:
            sizes = [len(pending_now[i].queries) for i in model]
            flat = [q for i in model for q in pending_now[i].queries]

            def predict() -> list[Any]:
                predictions = world_model.predict(flat)
                out, at = [], 0
                for size in sizes:
                    out.append(predictions[at : at + size])
                    at += size
                return out

            _answer(model, predict, replies, results, model_s)
        for i, reply in replies.items():
            advance(i, reply)
    return results  # type: ignore[return-value]


def _answer(ids: list[int], call: Any, replies: dict[int, Any], results: list[Any], model_s: list[float]) -> None:
    began = time.perf_counter()
    try:
        answers = call()
        if len(answers) != len(ids):
            raise RuntimeError(f"model returned {len(answers)} answers for {len(ids)} requests")
    except Exception as exc:
        for i in ids:
            results[i] = exc
        return
    finally:
        for i in ids:
            model_s[i] += (time.perf_counter() - began) / len(ids)
    replies.update(zip(ids, answers))


class Components:
    """The policy, world model, strategy and agent of one configuration, built once per worker process."""

    def __init__(self, config: AgentConfig) -> None:
        reg = registry()
        self.config = config
        self.policy = reg.build("policies", config.policy, **config.policy_options)
        self.world_model = (
            reg.build("world_models", config.world_model, **config.world_model_options) if config.world_model else None
        )
        self.strategies: dict[str, Any] = {}
        self.envs: dict[str, list[Any]] = defaultdict(list)

    def strategy_name(self, env: Any) -> str | None:
        if self.world_model is None:
            return None
        name = self.config.strategy
        return env.protocol.default_strategy if name in (None, "auto") else name

    def agent_for(self, env: Any) -> tuple[Agent, str | None]:
        name = self.strategy_name(env)
        if name is None:
            return Agent(config=self.config.search), None
        if name not in self.strategies:
            self.strategies[name] = registry().build("scoring_strategies", name)
        agent = Agent(self.strategies[name], self.config.search,
                      world_model_uses_temperature=getattr(self.world_model, "uses_temperature", True))
        return agent, name

    def take_envs(self, job: EpisodeJob, count: int) -> list[Any]:
        key = f"{job.env}|{sorted(job.env_options.items())}"
        pool = self.envs[key]
        while len(pool) < count:
            env = registry().make_environment(job.env, **job.env_options)
            env.record_keyframes = self.needs_images
            pool.append(env)
        return pool[:count]

    @property
    def needs_images(self) -> bool:
        models = [self.policy] + ([self.world_model] if self.world_model is not None else [])
        return any(getattr(m, "uses_images", True) for m in models)


_COMPONENTS: dict[str, Components] = {}


def components(config: AgentConfig) -> Components:
    key = config.model_dump_json()
    if key not in _COMPONENTS:
        _COMPONENTS[key] = Components(config)
    return _COMPONENTS[key]


def run_batch(config: AgentConfig, jobs: list[EpisodeJob]) -> list[EpisodeRecord]:
    """Play a batch of episodes in lockstep (what an executor runs in a worker). Failures become error records."""
    began = time.perf_counter()
    parts = components(config)
    setup = time.perf_counter() - began
    by_env: dict[str, list[EpisodeJob]] = defaultdict(list)
    for job in jobs:
        by_env[f"{job.env}|{sorted(job.env_options.items())}"].append(job)
    gens, order = [], []
    for same_env in by_env.values():
        made = time.perf_counter()
        envs = parts.take_envs(same_env[0], len(same_env))
        setup += time.perf_counter() - made
        for env, job in zip(envs, same_env):
            agent, strategy = parts.agent_for(env)
            resolved = config.model_copy(update={"strategy": strategy})
            gens.append(play_episode(env, job, agent, resolved, parts.needs_images))
            order.append((job, resolved, env.protocol.max_attempts))
    records = []
    for (job, resolved, max_attempts), result in zip(order, drive(gens, parts.policy, parts.world_model)):
        if isinstance(result, BaseException):
            limit = min(job.attempts or max_attempts, max_attempts)
            result = episode_record(job, resolved, limit, [], error=f"{type(result).__name__}: {result}")
        records.append(result)
    for record in records:
        record.timing.worker_s = (time.perf_counter() - began) / len(records)
        record.timing.setup_s = setup / len(records)
    return records
