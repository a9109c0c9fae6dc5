"""`icprl bench`: one agent configuration over envs × tasks × runs, resumable, in parallel, with progress."""

from __future__ import annotations

import functools
import json
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field

from icprl_core import provenance
from icprl_core.metrics import summarize
from icprl_core.models import AgentConfig, EpisodeJob, EpisodeRecord
from icprl_core.plugins import RegistryError, registry
from icprl_core.report import write_summary
from icprl_core.results import CONFIG, EPISODES, ResultsFile, atomic_write, episode_key
from icprl_core.runner import run_batch
from icprl_core.seeds import episode_seed
from icprl_core.validation import one_line

SUMMARY_EVERY_S = 5.0


class BenchConfig(BaseModel):
    envs: list[str]
    split: str = "test"
    tasks: int | None = Field(default=None, ge=1)
    attempts: int | None = Field(default=None, ge=1)
    runs: int = Field(default=1, ge=1)
    seed: int = 0
    workers: int = Field(default=1, ge=1)
    executor: str = "local"
    executor_options: dict[str, Any] = Field(default_factory=dict)
    batch_size: int = Field(default=8, ge=1)
    env_options: dict[str, dict[str, Any]] = Field(default_factory=dict)
    agent: AgentConfig = Field(default_factory=AgentConfig)

    def identity(self) -> dict[str, Any]:
        """What must match for `--resume` to continue a run (not where or how fast it runs)."""
        return self.model_dump(exclude={"workers", "executor", "executor_options", "batch_size"})


class BenchError(Exception):
    """A configuration the user can fix; the message says how."""


def validate(config: BenchConfig) -> None:
    """Fail before any work with one line naming the valid choices."""
    reg = registry()
    for env in config.envs:
        reg.get("environments", env)
    reg.get("policies", config.agent.policy)
    if config.agent.world_model:
        reg.get("world_models", config.agent.world_model)
        if config.agent.strategy not in (None, "auto"):
            reg.get("scoring_strategies", config.agent.strategy)
    elif config.agent.strategy not in (None, "auto"):
        raise BenchError(f"--strategy {config.agent.strategy} needs a --world-model to score with")
    reg.get("executors", config.executor)


def needs(config: BenchConfig) -> dict[str, list[str]]:
    """The components a run's work needs on every machine that plays it (`Executor.prepare`)."""
    return {"environments": list(config.envs), "policies": [config.agent.policy],
            "world_models": [config.agent.world_model] if config.agent.world_model else []}


def plan_jobs(config: BenchConfig) -> list[EpisodeJob]:
    """Every episode of the run, in a fixed order: run, env, task."""
    task_lists = {}
    for env_name in config.envs:
        try:
            env = registry().make_environment(env_name, **config.env_options.get(env_name, {}))
        except RegistryError:
            raise
        except Exception as exc:  # a plugin's own failure (missing data, bad option value): one line, not a traceback
            raise BenchError(f"{env_name}: cannot be built: {type(exc).__name__}: {exc}") from None
        try:
            ids = env.task_ids(config.split)
        except KeyError as exc:  # UnknownSplit: its line names the env and the splits it has
            raise BenchError(str(exc).strip("'\"")) from None
        finally:
            env.close()
        if not ids:
            raise BenchError(f"{env_name}: split {config.split!r} has no tasks")
        task_lists[env_name] = ids[: config.tasks] if config.tasks else ids
    return [
        EpisodeJob(
            env=env_name,
            env_options=config.env_options.get(env_name, {}),
            task_id=task_id,
            run=run,
            seed=episode_seed(config.seed, run, env_name, task_id),
            attempts=config.attempts,
        )
        for run in range(config.runs)
        for env_name in config.envs
        for task_id in task_lists[env_name]
    ]


def prepare_out(config: BenchConfig, out: Path, resume: bool,
                components: dict[str, dict[str, Any]]) -> list[EpisodeRecord]:
    """Create or reopen the output folder; returns the episodes already recorded there. A run is continued only with
    the configuration and the components (provenance.py) it began with."""
    results = ResultsFile(out / EPISODES)
    config_path = out / CONFIG
    if config_path.exists():
        if not resume:
            raise BenchError(f"{out} already holds a run: pass --resume to continue it, or another --out")
        try:
            saved = BenchConfig.model_validate_json(config_path.read_text())
        except ValueError as exc:
            raise BenchError(f"{config_path}: unreadable run config ({exc})") from None
        if saved.identity() != config.identity():
            changed = sorted(k for k in config.identity() if saved.identity().get(k) != config.identity().get(k))
            raise BenchError(f"--resume with a different configuration ({', '.join(changed)} changed) than {out}")
        if why := provenance.refusal(out, components, "records", "run it again in another --out"):
            raise BenchError(why)
        try:
            return results.load()
        except ValueError as exc:  # CorruptResults: its line names the file and the line
            raise BenchError(str(exc)) from None
    out.mkdir(parents=True, exist_ok=True)
    provenance.write(out, components)
    atomic_write(config_path, config.model_dump_json(indent=2) + "\n")
    return []


def batches(jobs: list[EpisodeJob], size: int) -> Iterator[list[EpisodeJob]]:
    by_env: dict[tuple[str, int], list[EpisodeJob]] = defaultdict(list)
    for job in jobs:
        by_env[(job.env, job.run)].append(job)
    for group in by_env.values():
        for i in range(0, len(group), size):
            yield group[i : i + size]


def default_out(config: BenchConfig) -> Path:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    agent = config.agent.policy + (f"+{config.agent.world_model}" if config.agent.world_model else "")
    return Path("runs") / f"{stamp}-{agent}"


def run_bench(
    config: BenchConfig,
    out: Path,
    resume: bool = False,
    on_progress: Callable[[EpisodeRecord, dict[str, tuple[int, int, int]]], None] | None = None,
) -> dict[str, Any]:
    """Run (or continue) a benchmark; returns the summary. Records are appended as episodes finish."""
    validate(config)
    jobs = plan_jobs(config)
    try:
        components = provenance.record(provenance.run_components(config))
    except (ValueError, FileNotFoundError) as exc:  # a fingerprint refused its options (a missing checkpoint, say)
        raise BenchError(one_line(exc)) from None
    done = prepare_out(config, out, resume, components)
    planned = {(j.env, j.task_id, j.run) for j in jobs}
    # The last record of an episode stands; one that ended in an error (a model server down, say) is played again.
    latest = {episode_key(r): r for r in done if episode_key(r) in planned}
    records = [r for r in latest.values() if not r.error]
    finished = {episode_key(r) for r in records}
    todo = [j for j in jobs if (j.env, j.task_id, j.run) not in finished]
    counts: dict[str, list[int]] = {env: [0, 0, 0] for env in config.envs}  # done, solved, total
    for job in jobs:
        counts[job.env][2] += 1
    for r in records:
        counts[r.env][0] += 1
        counts[r.env][1] += int(r.solved)
    results = ResultsFile(out / EPISODES)
    began = time.monotonic()
    finished_at: dict[str, float] = {}

    agent = config.agent
    models = {role: str(options["model"]) for role, options in
              (("policy", agent.policy_options), ("world_model", agent.world_model_options)) if "model" in options}

    def summary() -> dict[str, Any]:
        summaries = summarize(records)
        for env, s in summaries.items():
            s.models = models
            if env in finished_at:
                s.timing["wall_s"] = finished_at[env]
        return summaries

    try:
        executor = registry().build("executors", config.executor, workers=config.workers, **config.executor_options)
        if hasattr(executor, "prepare"):
            executor.prepare(needs(config))
    except (RegistryError, ValueError) as exc:
        raise BenchError(str(exc)) from None
    work = functools.partial(run_batch, config.agent)
    last_summary = time.monotonic()
    try:
        for batch_records in executor.run(work, batches(todo, config.batch_size)):
            results.append(batch_records)
            records.extend(batch_records)
            for r in batch_records:
                counts[r.env][0] += 1
                counts[r.env][1] += int(r.solved)
                finished_at[r.env] = time.monotonic() - began
                if on_progress:
                    on_progress(r, {env: tuple(c) for env, c in counts.items()})
            if time.monotonic() - last_summary > SUMMARY_EVERY_S:
                write_summary(out, summary(), plot=False)
                last_summary = time.monotonic()
    finally:
        executor.close()
        if records:
            write_summary(out, summary())
    return json.loads((out / "summary.json").read_text()) if records else {}
