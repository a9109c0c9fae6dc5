"""World-model data curation (paper, Algorithm "World Model Dataset Curation"; SPEC §7).

Per task: S = the solving actions (the env's recorded solutions where it has them, else every action of the
discretized space that solves), capped; F = as many failing actions, each sampled uniformly and kept only when its
distance to every chosen action is ≥ ε; each action of S ∪ F is simulated from the initial state, its 5 post-action
keyframes kept, and an annotator writes its text (grounding, chain reaction, label).

Dataset format `icprl-wm-v1` (a folder):
- `manifest.json`: format, envs, split, seed, cap, annotator.
- `examples.jsonl`: one example per line: `id`, `env`, `task_id`, `action_text`, `label` (1 solved, 0 failed),
  `progress`, `events` (the simulator's sentences), `annotation` (the annotator's text), `observation_text`,
  `initial` and `annotated` (PNG paths of the task's initial images, relative to the folder) and `frames` (the 5
  keyframe PNG paths).
- `done.jsonl`: one line per finished task (`env`, `task_id`, `examples`), what `--resume` skips.
- `images/<env>/<task>/...png`.
"""

from __future__ import annotations

import json
import multiprocessing
import re
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from pydantic import BaseModel, Field

from icprl_core.env import act
from icprl_core.plugins import registry
from icprl_core.results import atomic_write
from icprl_core.seeds import derive_seed

FORMAT = "icprl-wm-v1"
MAX_FAILURE_TRIES = 200


class CurateConfig(BaseModel):
    envs: list[str]
    split: str = "train"
    tasks: int | None = Field(default=None, ge=1)
    cap: int = Field(default=16, ge=1, description="at most this many solving actions per task (and as many failures)")
    seed: int = 0
    annotator: str = "template"
    env_options: dict[str, dict[str, Any]] = Field(default_factory=dict)


class Example(BaseModel):
    id: str
    env: str
    task_id: str
    action_text: str
    label: int
    progress: float
    events: list[str]
    annotation: str
    observation_text: str
    initial: str
    annotated: str
    frames: list[str]


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _simulate(env: Any, task_id: str, text: str) -> dict[str, Any]:
    env.reset(options={"task_id": task_id})
    return act(env, text)[3]


def solving_actions(env: Any, task_id: str, cap: int, rng: np.random.Generator) -> list[str]:
    """Phase 1: the recorded solutions, or an enumeration of the discretized space; at most `cap`, spread evenly."""
    recorded = list(env.solutions(task_id))
    if recorded:
        found = recorded
    elif hasattr(env.codec, "actions"):
        env.record_keyframes = False
        found = [env.codec.format(a) for a in env.codec.actions() if _simulate(env, task_id, env.codec.format(a))["solved"]]
    else:
        raise ValueError(f"{env.protocol.name}: no recorded solutions and no finite action space to enumerate")
    if len(found) > cap:
        found = [found[i] for i in sorted(rng.choice(len(found), cap, replace=False))]
    return found


def failing_actions(env: Any, task_id: str, chosen: list[str], rng: np.random.Generator) -> list[str]:
    """Phase 2: |S| failing actions, each at distance ≥ ε from every action chosen so far."""
    codec = env.codec
    kept = [codec.parse(t) for t in chosen]
    failures: list[str] = []
    env.record_keyframes = False
    for _ in range(MAX_FAILURE_TRIES):
        if len(failures) >= len(chosen):
            break
        candidate = codec.sample(rng)
        if any(codec.distance(candidate, other) < codec.epsilon for other in kept):
            continue
        text = codec.format(candidate)
        if not _simulate(env, task_id, text)["solved"]:
            failures.append(text)
            kept.append(candidate)
    return failures


def curate_task(config: CurateConfig, env_name: str, task_id: str, out: Path) -> list[dict[str, Any]]:
    """Curate one task; writes its images and returns its examples (as dicts)."""
    env = registry().make_environment(env_name, **config.env_options.get(env_name, {}))
    annotator = registry().build("annotators", config.annotator)
    rng = np.random.default_rng(derive_seed("curate", config.seed, env_name, task_id))
    env.reset(options={"task_id": task_id})  # some envs fit their codec to the task (the number of blocks, say)
    solutions = solving_actions(env, task_id, config.cap, rng)
    if not solutions:
        return []
    failures = failing_actions(env, task_id, solutions, rng)
    folder = Path("images") / _safe(env_name) / _safe(task_id)
    (out / folder).mkdir(parents=True, exist_ok=True)
    env.reset(options={"task_id": task_id})
    initial = env.observation
    Image.fromarray(initial.image).save(out / folder / "initial.png")
    Image.fromarray(initial.annotated).save(out / folder / "annotated.png")
    env.record_keyframes = True
    examples = []
    for i, text in enumerate(solutions + failures):
        info = _simulate(env, task_id, text)
        frames = []
        for k, frame in enumerate(info["keyframes"]):
            path = folder / f"{i:03d}_k{k + 1}.png"
            Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(out / path)
            frames.append(str(path))
        example = {
            "id": f"{env_name}/{task_id}/{i}",
            "env": env_name,
            "task_id": task_id,
            "action_text": info["action_text"],
            "label": int(bool(info["solved"])),
            "progress": float(info["progress"]),
            "events": [str(e) for e in info.get("events", [])],
            "observation_text": initial.text,
            "initial": str(folder / "initial.png"),
            "annotated": str(folder / "annotated.png"),
            "frames": frames,
        }
        example["annotation"] = annotator.annotate(example)
        examples.append(Example.model_validate(example).model_dump())
    env.close()
    return examples


def _work(args: tuple[CurateConfig, str, str, Path]) -> tuple[str, str, list[dict[str, Any]]]:
    config, env_name, task_id, out = args
    return env_name, task_id, curate_task(config, env_name, task_id, out)


def curate(
    config: CurateConfig, out: Path, workers: int = 1, resume: bool = False,
    on_task: Callable[[str, str, int, int], None] | None = None,
) -> dict[str, int]:
    """Curate a dataset into `out` (resumable); returns counts of tasks, positives and negatives."""
    reg = registry()
    for env_name in config.envs:
        reg.get("environments", env_name)
    reg.get("annotators", config.annotator)
    manifest = out / "manifest.json"
    if manifest.exists() and not resume:
        raise ValueError(f"{out} already holds a dataset: pass --resume to continue it, or another --out")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(manifest, json.dumps({"format": FORMAT, **config.model_dump()}, indent=2) + "\n")
    done = _finished_tasks(out)
    jobs = []
    for env_name in config.envs:
        env = reg.make_environment(env_name, **config.env_options.get(env_name, {}))
        ids = env.task_ids(config.split)
        env.close()
        ids = ids[: config.tasks] if config.tasks else ids
        jobs += [(config, env_name, t, out) for t in ids if (env_name, t) not in done]
    counts = {"tasks": 0, "positives": 0, "negatives": 0}
    total = len(jobs)
    for env_name, task_id, examples in _map(jobs, workers):
        with open(out / "examples.jsonl", "a", encoding="utf-8") as handle:
            for example in examples:
                handle.write(json.dumps(example) + "\n")
        with open(out / "done.jsonl", "a", encoding="utf-8") as handle:
            handle.write(json.dumps({"env": env_name, "task_id": task_id, "examples": len(examples)}) + "\n")
        counts["tasks"] += 1
        counts["positives"] += sum(e["label"] for e in examples)
        counts["negatives"] += sum(1 - e["label"] for e in examples)
        if on_task:
            on_task(env_name, task_id, counts["tasks"], total)
    return counts


def _finished_tasks(out: Path) -> set[tuple[str, str]]:
    """Tasks recorded as done; examples of unfinished tasks and torn lines (a kill) are dropped from the file."""
    done: set[tuple[str, str]] = set()
    done_path, examples_path = out / "done.jsonl", out / "examples.jsonl"
    if done_path.exists():
        for line in done_path.read_text().splitlines(keepends=True):
            if line.endswith("\n") and line.strip():
                item = json.loads(line)
                done.add((item["env"], item["task_id"]))
        atomic_write(done_path, "".join(json.dumps({"env": e, "task_id": t}) + "\n" for e, t in sorted(done)))
    if examples_path.exists():
        keep = []
        for line in examples_path.read_text().splitlines(keepends=True):
            if line.endswith("\n") and line.strip():
                item = json.loads(line)
                if (item["env"], item["task_id"]) in done:
                    keep.append(line)
        atomic_write(examples_path, "".join(keep))
    return done


def _map(jobs: list[tuple], workers: int) -> Iterator[tuple[str, str, list[dict[str, Any]]]]:
    if workers <= 1:
        yield from map(_work, jobs)
        return
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield from pool.map(_work, jobs)


def load_examples(data: Path) -> list[Example]:
    """The examples of a curated dataset, validated (a dataset is untrusted input too)."""
    manifest = json.loads((Path(data) / "manifest.json").read_text())
    if manifest.get("format") != FORMAT:
        raise ValueError(f"{data}: not an {FORMAT} dataset (format {manifest.get('format')!r})")
    lines = (Path(data) / "examples.jsonl").read_text().splitlines()
    return [Example.model_validate_json(line) for line in lines if line.strip()]

