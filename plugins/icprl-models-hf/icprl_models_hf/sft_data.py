"""Policy SFT data (paper, "Training Stage"; SPEC §7): conversations rebuilt from finished runs or curated solutions.

Multi-attempt (`from_runs`): every solved episode of `icprl bench` runs (any agent: an API model, the oracle agent as a
stand-in expert) becomes one conversation of turns, one per decision up to the solving attempt (attempts after it are
cut; failed and errored episodes are left out). A turn is exactly what the runner showed a policy: the episode is
replayed in the (deterministic) simulator by the core's own `play_episode`, driven by `ReplayAgent`, which answers
each request with the recorded action text and keeps the request; `vla_prompt` turns each request into the prompt
(system, text with the history of failed attempts, observation and keyframe images). The run's `config.json` gives
the env options and `history_images`. An episode whose replay does not reproduce the recorded outcomes (another
version of an env, say) is skipped and counted as `mismatched`.

Single-attempt (`from_curated`, the paper's `single` ablation): the solving actions of an `icprl curate` dataset
(label 1), each as a one-turn conversation on the task's first attempt (same runner path, empty history), taken
round-robin over the tasks and capped (to the size of the multi-attempt set, for a fair comparison).

Dataset format `icprl-sft-v1` (a folder):
- `manifest.json`: `format`, `kind` (`multi` or `single`), `sources` (run folders or the curated folder),
  `conversations`, `turns`, and the counts left out (`unsolved`, `errors`, `mismatched`; `capped_from` for single).
- `examples.jsonl`: one conversation per line: `id`, `env`, `task_id`, `run`, `seed`, `policy` (who played it),
  `source`, `attempts` (attempts up to the solving one), and `turns`, each with `attempt`, `step` (0-based within the
  attempt), `system`, `text` (the prompt text), `images` (`label`, `path`, `keep`: the current observation is never
  dropped when a prompt must shrink), `answer` (the recorded action text: the target) and `solved`.
- `images/<sha256>.png`: each distinct image once, named by the hash of its pixels (shape and bytes), so the
  observation and keyframes repeated across turns are stored once.
Training (`icprl_models_hf.sft`) rebuilds each turn's `Prompt` from these fields; the loss is on `answer` alone.
"""

from __future__ import annotations

import hashlib
import json
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from PIL import Image
from pydantic import BaseModel

from icprl_core.agent import Decision, DecisionGen
from icprl_core.bench import CONFIG, BenchConfig
from icprl_core.curate import load_examples
from icprl_core.models import AgentConfig, DecisionRequest, EpisodeJob, EpisodeRecord
from icprl_core.plugins import registry
from icprl_core.prompting import Prompt, PromptImage, vla_prompt
from icprl_core.results import EPISODES, ResultsFile, atomic_write
from icprl_core.runner import drive, play_episode
from icprl_core.seeds import derive_seed

FORMAT = "icprl-sft-v1"


class SFTDataError(ValueError):
    """Data the user can fix (not a run folder, no solved episode, a different format); one line."""


class TurnImage(BaseModel):
    label: str
    path: str
    keep: bool = False


class Turn(BaseModel):
    attempt: int
    step: int
    system: str
    text: str
    images: list[TurnImage]
    answer: str
    solved: bool


class Conversation(BaseModel):
    id: str
    env: str
    task_id: str
    run: int
    seed: int
    policy: str
    source: str
    attempts: int
    turns: list[Turn]


class ReplayAgent:
    """The agent the runner drives during a replay: answers each request with the next recorded action text (the
    empty answer, a no-op window, once they run out) and keeps every request it was given."""

    def __init__(self, texts: Sequence[str]) -> None:
        self.texts = list(texts)
        self.requests: list[DecisionRequest] = []

    def decide(self, request: DecisionRequest) -> DecisionGen:
        yield from ()  # no model call: the answer is on record
        self.requests.append(request)
        at = len(self.requests) - 1
        return Decision(self.texts[at] if at < len(self.texts) else "")


def recorded_decisions(record: EpisodeRecord) -> list[str]:
    """The action text of every decision up to the first solving attempt (attempts after it are cut)."""
    texts = []
    for attempt in record.attempts:
        texts += [s.action_text for s in attempt.steps] if attempt.steps else [attempt.action_text]
        if attempt.solved:
            break
    return texts


def replay(env: Any, job: EpisodeJob, texts: Sequence[str], history_images: int,
           policy: str = "") -> tuple[EpisodeRecord, list[DecisionRequest]]:
    """Play the episode again through the core's runner with the given answers; its record and the requests."""
    agent = ReplayAgent(texts)
    named = AgentConfig(policy=policy, history_images=history_images)
    (result,) = drive([play_episode(env, job, agent, named)], policy=None, world_model=None)
    if isinstance(result, BaseException):
        raise result
    return result, agent.requests


def _same_outcomes(replayed: EpisodeRecord, record: EpisodeRecord, attempts: int) -> bool:
    got = [(a.action_text, a.valid, a.solved) for a in replayed.attempts]
    want = [(a.action_text, a.valid, a.solved) for a in record.attempts[:attempts]]
    return got == want


class ImageStore:
    """Writes each distinct image once under `images/`, named by the hash of its pixels."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        (self.out / "images").mkdir(parents=True, exist_ok=True)
        self.known: set[str] = set()

    def put(self, pixels: np.ndarray) -> str:
        array = np.ascontiguousarray(pixels, dtype=np.uint8)
        digest = hashlib.sha256(repr(array.shape).encode() + array.tobytes()).hexdigest()
        path = f"images/{digest}.png"
        if digest not in self.known:
            if not (self.out / path).exists():
                Image.fromarray(array).save(self.out / path)
            self.known.add(digest)
        return path


def turns_of(requests: Sequence[DecisionRequest], replayed: EpisodeRecord, store: ImageStore) -> list[Turn]:
    """One turn per request: the prompt the runner's request makes, with the answer given to it."""
    outcomes = [(a.index, s, st.action_text, st.solved) for a in replayed.attempts
                for s, st in enumerate(a.steps or [a])]
    turns = []
    for request, (attempt, step, answer, solved) in zip(requests, outcomes):
        prompt = vla_prompt(request)
        images = [TurnImage(label=im.label, path=store.put(im.pixels), keep=im.keep) for im in prompt.images]
        turns.append(Turn(attempt=attempt, step=step, system=prompt.system, text=prompt.text, images=images,
                          answer=answer, solved=solved))
    return turns


class _Envs:
    """One environment per (name, options), keyframes on: what the runner builds for a policy that sees images."""

    def __init__(self) -> None:
        self.made: dict[str, Any] = {}

    def get(self, name: str, options: dict[str, Any]) -> Any:
        key = f"{name}|{sorted(options.items())}"
        if key not in self.made:
            self.made[key] = registry().make_environment(name, **options)
            self.made[key].record_keyframes = True
        return self.made[key]


def from_runs(runs: Iterable[Path], out: Path, envs: Sequence[str] | None = None) -> dict[str, Any]:
    """Write the multi-attempt dataset of the solved episodes of finished runs to `out`; returns its manifest."""
    out = Path(out)
    store, made = ImageStore(out), _Envs()
    conversations: list[Conversation] = []
    counts = {"unsolved": 0, "errors": 0, "mismatched": 0}
    sources = []
    for run_dir in runs:
        run_dir = Path(run_dir)
        if not (run_dir / CONFIG).exists() or not (run_dir / EPISODES).exists():
            raise SFTDataError(f"{run_dir}: not a finished `icprl bench` run (no {CONFIG} and {EPISODES})")
        config = BenchConfig.model_validate_json((run_dir / CONFIG).read_text())
        sources.append(str(run_dir))
        latest = {(r.env, r.task_id, r.run): r for r in ResultsFile(run_dir / EPISODES).load()}
        for record in latest.values():
            if envs and record.env not in envs:
                continue
            if record.error:
                counts["errors"] += 1
                continue
            if not record.solved:
                counts["unsolved"] += 1
                continue
            attempts = next(a.index for a in record.attempts if a.solved)
            options = config.env_options.get(record.env, {})
            job = EpisodeJob(env=record.env, env_options=options, task_id=record.task_id, run=record.run,
                             seed=record.seed, attempts=record.max_attempts)
            env = made.get(record.env, options)
            replayed, requests = replay(env, job, recorded_decisions(record), config.agent.history_images,
                                        record.policy)
            if not _same_outcomes(replayed, record, attempts):
                counts["mismatched"] += 1
                continue
            conversations.append(Conversation(
                id=f"{run_dir.name}/{record.env}/{record.task_id}/{record.run}", env=record.env,
                task_id=record.task_id, run=record.run, seed=record.seed, policy=record.policy, source=str(run_dir),
                attempts=attempts, turns=turns_of(requests, replayed, store)))
    if not conversations:
        raise SFTDataError(f"no solved episode to learn from in {', '.join(sources) or 'no runs'} "
                           f"({counts['unsolved']} unsolved, {counts['errors']} errors, "
                           f"{counts['mismatched']} not reproduced)")
    return write_dataset(out, "multi", sources, conversations, counts)


def from_curated(data: Path, out: Path, cap: int | None = None, envs: Sequence[str] | None = None,
                 seed: int = 0) -> dict[str, Any]:
    """Write the single-attempt dataset (curated solving actions, one turn each, at most `cap`) to `out`."""
    data, out = Path(data), Path(out)
    manifest = json.loads((data / "manifest.json").read_text())
    by_task: dict[tuple[str, str], list[str]] = defaultdict(list)
    for example in load_examples(data):
        if example.label == 1 and not example.prefix and (not envs or example.env in envs):  # first turns only
            by_task[(example.env, example.task_id)].append(example.action_text)
    chosen = _round_robin(by_task, cap)
    store, made = ImageStore(out), _Envs()
    conversations = []
    mismatched = 0
    for env_name, task_id, text in chosen:
        options = manifest.get("env_options", {}).get(env_name, {})
        job = EpisodeJob(env=env_name, env_options=options, task_id=task_id, run=0,
                         seed=derive_seed(seed, "sft-single", env_name, task_id), attempts=1)
        replayed, requests = replay(made.get(env_name, options), job, [text], history_images=0)
        if not replayed.solved:  # a multi-step plan solves with no-op windows after it, as curation labels it
            mismatched += 1
            continue
        turn = turns_of(requests[:1], replayed, store)[0].model_copy(update={"solved": True})
        conversations.append(Conversation(
            id=f"{env_name}/{task_id}/{len(conversations)}", env=env_name, task_id=task_id, run=0, seed=job.seed,
            policy="enumeration", source=str(data), attempts=1, turns=[turn]))
    if not conversations:
        raise SFTDataError(f"{data}: no solving action to learn from")
    counts = {"capped_from": sum(len(v) for v in by_task.values()), "mismatched": mismatched}
    return write_dataset(out, "single", [str(data)], conversations, counts)


def _round_robin(by_task: dict[tuple[str, str], list[str]], cap: int | None) -> list[tuple[str, str, str]]:
    """Solving actions taken one per task in turn (tasks in dataset order), so a cap spreads over the tasks."""
    chosen, depth = [], 0
    while any(len(v) > depth for v in by_task.values()):
        for (env, task), texts in by_task.items():
            if len(texts) > depth:
                chosen.append((env, task, texts[depth]))
        depth += 1
    return chosen[:cap] if cap is not None else chosen


def write_dataset(out: Path, kind: Literal["multi", "single"], sources: list[str],
                  conversations: Sequence[Conversation], counts: dict[str, int]) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "examples.jsonl", "".join(c.model_dump_json() + "\n" for c in conversations))
    manifest = {"format": FORMAT, "kind": kind, "sources": sources, "conversations": len(conversations),
                "turns": sum(len(c.turns) for c in conversations), **counts}
    atomic_write(out / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return manifest


def load_conversations(data: Path) -> list[Conversation]:
    """The conversations of an `icprl-sft-v1` dataset, validated (a dataset is untrusted input too)."""
    data = Path(data)
    try:
        manifest = json.loads((data / "manifest.json").read_text())
    except (OSError, ValueError) as exc:
        raise SFTDataError(f"{data}: no readable manifest.json ({type(exc).__name__})") from None
    if manifest.get("format") != FORMAT:
        raise SFTDataError(f"{data}: not an {FORMAT} dataset (format {manifest.get('format')!r})")
    lines = (data / "examples.jsonl").read_text().splitlines()
    return [Conversation.model_validate_json(line) for line in lines if line.strip()]


def turn_prompt(data: Path, turn: Turn) -> Prompt:
    """The turn's prompt, as `vla_prompt` built it for the runner's request."""
    images = []
    for image in turn.images:
        path = (Path(data) / image.path).resolve()
        if Path(data).resolve() not in path.parents:
            raise SFTDataError(f"{data}: image path {image.path!r} leaves the dataset folder")
        images.append(PromptImage(label=image.label, pixels=np.asarray(Image.open(path).convert("RGB")),
                                  keep=image.keep))
    return Prompt(system=turn.system, text=turn.text, images=images)
