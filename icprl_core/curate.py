"""World-model data curation (paper, Algorithm "World Model Dataset Curation"; SPEC §7).

Per task: S = the solving actions (the first actions of the env's recorded solving plays that solve by the label
below, then every action of the discretized space that does, or as many uniform samples where the space has no
enumeration), capped; F = as many failing actions, each sampled uniformly and kept only when its distance to every
chosen action is ≥ ε. With `solving="sampled"` S skips the recorded plays (the solving actions of the enumeration or
of the uniform samples), so that both labels come from one distribution, the one a ranking policy's candidates come
from: recorded solutions have a form of their own (I-PHYRE's leave blocks unclicked, uniform samples almost never
do). With `solving="both"` S is the recorded plays' solving actions and then sampled ones up to the cap, so that a
model learns both forms. Each action of S ∪ F is simulated from the initial state, its 5 post-action keyframes kept,
and an annotator writes its text (grounding, chain reaction, label). With `states="solutions"` a multi-step env's
task also gives examples in every state its recorded solving plays pass through (the state after each proper prefix
of a play, S and F drawn there as at the start), since the search judges actions in such states too.

The label of an action is the outcome of the attempt it begins when the action is kept: in a multi-step env
(Kinetix, Angry Birds, Cut the Rope) every remaining step of the attempt repeats it (Kinetix holds the controls, Angry
Birds fires the same shot with the next bird, and where a repeat is not valid, a cut rope say, the world runs on as if
nothing were done), so p_succ is "this action, kept, solves the task from here"; in a one-step env and where each step
is an attempt (Pooltool), the step's own outcome. With `continuation="lookahead"` the attempt goes on after the action
with one more decision taken well: solved when the action solves, or some next action of the enumerated space, kept,
then does. Why: kept, the first cut of a Cut the Rope level that needs two is a failure whichever cut it is, so the
label says nothing of the decision most test levels begin with. The keyframes are those of the action's own step.

Dataset format `icprl-wm-v1` (a folder):
- `manifest.json`: format and the configuration (envs, split, tasks, cap, seed, annotator, env options), and
  `provenance.json`, what the envs and the annotator were (`icprl_core/provenance.py`); `--resume` refuses a different
  configuration or changed components.
- `examples.jsonl`: one example per line, the tasks in the split's order whatever the workers: `id`, `env`,
  `task_id`, `action_text`, `label` (1 solved, 0 failed), `progress`, `events` (the simulator's sentences),
  `annotation` (the annotator's text), `observation_text`, `initial` and `annotated` (PNG paths of the decision
  state's images, relative to the folder), `prefix` (the attempt's actions before the decision; empty: the task's
  initial state) and `frames` (the 5 keyframe PNG paths; empty in a dataset curated with `frames: false`, the
  paper's "w/o 5 Frames" ablation).
- `done.jsonl`: one line per finished task (`env`, `task_id`, `examples`), what `--resume` skips.
- `images/<env>/<task>/...png`.
"""

from __future__ import annotations

import functools
import io
import json
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from PIL import Image
from pydantic import BaseModel, Field

from icprl_core import provenance
from icprl_core.env import act, start
from icprl_core.plugins import registry
from icprl_core.protocols import EnumerableCodec
from icprl_core.results import atomic_write
from icprl_core.seeds import derive_seed

FORMAT = "icprl-wm-v1"
MAX_FAILURE_TRIES = 200
MAX_SOLVING_TRIES = 400  # uniform samples tried for solving actions where the action space has no enumeration
MAX_ENUMERATION = 4096  # a finite action space larger than this is sampled instead


class CurateError(ValueError):
    """A curation the user can fix (a split an env lacks, a changed configuration on --resume); one line."""


class CurateConfig(BaseModel):
    envs: list[str]
    split: str = "train"
    tasks: int | None = Field(default=None, ge=1)
    cap: int = Field(default=16, ge=1, description="at most this many solving actions per task (and as many failures)")
    solving: Literal["recorded", "sampled", "both"] = Field(
        default="recorded", description="solving actions from the recorded plays first (the paper's), sampled only, "
        "or both: the recorded ones and then sampled ones up to the cap")
    samples: int | None = Field(default=None, ge=1, description="uniform samples tried per task for each label "
                                f"(default {MAX_SOLVING_TRIES} for solving actions, {MAX_FAILURE_TRIES} for failures)")
    continuation: Literal["kept", "lookahead"] = Field(
        default="kept", description="how a multi-step env's attempt goes on after the labelled action: the action "
        "kept, or one more decision, the best next action of the enumerated space kept (module docstring)")
    states: Literal["initial", "solutions"] = Field(
        default="initial", description="decide in each task's initial state only (the paper's), or also in every "
        "state a recorded solving play passes through (multi-step envs)")
    seed: int = 0
    annotator: str = "template"
    frames: bool = Field(default=True, description="keep the 5 post-action keyframes (False: the w/o-frames ablation)")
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
    prefix: list[str] = Field(default_factory=list)  # the attempt's actions before this decision (none: the start)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def replay(env: Any, task_id: str, prefix: Sequence[str] = ()) -> bool:
    """Start the task and take the prefix's actions (no keyframes): the decision state they lead to, deterministic.
    False where the prefix ended the attempt."""
    start(env, task_id)
    keep, env.record_keyframes = env.record_keyframes, False
    try:
        for text in prefix:
            _, terminated, truncated, info = act(env, text)
            if terminated or truncated or info["solved"]:  # a play that solves before its end: no state after this
                return False
        return True
    finally:
        env.record_keyframes = keep


def simulate_label(env: Any, task_id: str, text: str, prefix: Sequence[str] = (),
                   continuation: str = "kept") -> dict[str, Any]:
    """The info of the action's step from the state after `prefix` (the task's initial state by default), `solved`
    set by the label under `continuation` (module docstring)."""
    replay(env, task_id, prefix)
    _, terminated, truncated, info = act(env, text)
    info = {**info, "keyframes": list(info.get("keyframes", []))}
    solved = info["solved"]
    if env.protocol.max_steps_per_attempt > 1 and not (terminated or truncated or solved):
        if continuation == "lookahead":  # the action kept is among the next ones (or waiting is, where it cannot be)
            solved = any(simulate_label(env, task_id, after, (*prefix, text))["solved"]
                         for after in next_actions(env, task_id, (*prefix, text)))
        else:
            while not (terminated or truncated or solved):
                _, terminated, truncated, rest = act(env, text)  # the action kept (module docstring)
                solved = rest["solved"]
    return {**info, "solved": bool(solved)}


def enumerated(env: Any, task_id: str, prefix: Sequence[str] = ()) -> list[str] | None:
    """The distinct texts of the codec's actions in the state after `prefix` (replayed: a codec may read the live
    state, Cut the Rope's ropes); None where it has no enumeration or more than MAX_ENUMERATION actions."""
    replay(env, task_id, prefix)
    space = env.codec.actions() if isinstance(env.codec, EnumerableCodec) else None
    if space is None or len(space) > MAX_ENUMERATION:
        return None
    return list(dict.fromkeys(env.codec.format(a) for a in space))


def next_actions(env: Any, task_id: str, prefix: Sequence[str]) -> list[str]:
    """The enumerated actions of the state after `prefix` (the lookahead's next decision), no keyframes drawn."""
    texts = enumerated(env, task_id, prefix)
    if texts is None:
        raise CurateError(f"--continuation lookahead needs at most {MAX_ENUMERATION} enumerated actions per state; "
                          f"{type(env.codec).__name__} has more, or no enumeration")
    env.record_keyframes = False
    return texts


def solving_actions(env: Any, task_id: str, cap: int, rng: np.random.Generator, solving: str = "recorded",
                    tries: int = MAX_SOLVING_TRIES, prefix: Sequence[str] = (),
                    continuation: str = "kept") -> list[str]:
    """Phase 1: the next actions of the recorded plays (those that begin with `prefix`) that solve by the label, else
    those of the discretized space (enumerated, or `tries` uniform samples where it has no enumeration); `sampled`:
    only the latter; `both`: the recorded ones, then the space's others; at most `cap`, spread evenly (`both` keeps
    every recorded one where they are fewer than `cap`, and spreads the others over the rest)."""
    env.record_keyframes = False
    found = []
    if solving != "sampled":
        n = len(prefix)
        plays = [play[n:] for play in env.solutions(task_id) if len(play) > n and tuple(play[:n]) == tuple(prefix)]
        alone = [play[0] for play in plays if len(play) == 1]  # every recorded play solves: its last step by itself
        longer = dict.fromkeys(play[0] for play in plays if len(play) > 1)
        found = list(dict.fromkeys(
            alone + [text for text in longer if simulate_label(env, task_id, text, prefix, continuation)["solved"]]))
    recorded: list[str] = []
    if solving == "both" and len(found) < cap:
        recorded, found = found, []  # kept whole; the space's other solving actions fill the rest of the cap
    if not found:
        texts = enumerated(env, task_id, prefix)
        if texts is None:
            texts = list(dict.fromkeys(env.codec.format(env.codec.sample(rng)) for _ in range(tries)))
        found = [text for text in texts if text not in recorded
                 and simulate_label(env, task_id, text, prefix, continuation)["solved"]]
    room = cap - len(recorded)
    if len(found) > room:
        found = [found[i] for i in sorted(rng.choice(len(found), room, replace=False))]
    return recorded + found


def failing_actions(env: Any, task_id: str, chosen: list[str], rng: np.random.Generator,
                    tries: int = MAX_FAILURE_TRIES, prefix: Sequence[str] = (),
                    continuation: str = "kept") -> list[str]:
    """Phase 2: |S| failing actions among `tries` uniform samples, each at distance ≥ ε from every action chosen so
    far."""
    env.record_keyframes = False
    replay(env, task_id, prefix)  # a codec may read the live state (Cut the Rope's ropes): parse and sample there
    codec = env.codec
    kept = [codec.parse(t) for t in chosen]
    failures: list[str] = []
    for _ in range(tries):
        if len(failures) >= len(chosen):
            break
        candidate = codec.sample(rng)
        if any(codec.distance(candidate, other) < codec.epsilon for other in kept):
            continue
        text = codec.format(candidate)
        solved = simulate_label(env, task_id, text, prefix, continuation)["solved"]
        replay(env, task_id, prefix)
        if not solved:
            failures.append(text)
            kept.append(candidate)
    return failures


def _png(pixels: Any) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def curate_task(config: CurateConfig, env_name: str, task_id: str) -> tuple[list[dict[str, Any]], dict[str, bytes]]:
    """Curate one task: its examples (as dicts) and its images (PNG bytes by path relative to the dataset), which the
    driver writes, so that a worker on another machine needs no access to the dataset's folder."""
    env = registry().make_environment(env_name, **config.env_options.get(env_name, {}))
    annotator = registry().build("annotators", config.annotator)
    rng = np.random.default_rng(derive_seed("curate", config.seed, env_name, task_id))
    start(env, task_id)  # some envs fit their codec to the task (the number of blocks, say)
    prefixes: list[tuple[str, ...]] = [()]
    if config.states == "solutions" and env.protocol.max_steps_per_attempt > 1:
        prefixes += dict.fromkeys(tuple(play[:k]) for play in env.solutions(task_id) for k in range(1, len(play)))
    examples: list[dict[str, Any]] = []
    files: dict[str, bytes] = {}
    for n, prefix in enumerate(prefixes):
        examples += curate_state(config, env, annotator, rng, env_name, task_id, prefix, n, files)
    env.close()
    return examples, files


def curate_state(config: CurateConfig, env: Any, annotator: Any, rng: np.random.Generator, env_name: str,
                 task_id: str, prefix: tuple[str, ...], n: int, files: dict[str, bytes]) -> list[dict[str, Any]]:
    """The examples of the task's n-th decision state (after `prefix`; none where the prefix already ends the
    attempt or no action solves from there); its images are added to `files`."""
    name = f"{env_name}/{task_id}" + (f"/after{n}" if n else "")
    folder = Path("images") / _safe(env_name) / _safe(task_id) / (f"after{n}" if n else "")
    if not replay(env, task_id, prefix):
        return []
    solutions = solving_actions(env, task_id, config.cap, rng, solving=config.solving,
                                tries=config.samples or MAX_SOLVING_TRIES, prefix=prefix,
                                continuation=config.continuation)
    if not solutions:
        return []
    failures = failing_actions(env, task_id, solutions, rng, tries=config.samples or MAX_FAILURE_TRIES, prefix=prefix,
                               continuation=config.continuation)
    replay(env, task_id, prefix)
    state = env.observation
    files[str(folder / "initial.png")] = _png(state.image)
    files[str(folder / "annotated.png")] = _png(state.annotated)
    examples = []
    for i, text in enumerate(solutions + failures):
        env.record_keyframes = config.frames  # (the lookahead's simulations draw none)
        info = simulate_label(env, task_id, text, prefix, config.continuation)
        frames = []
        for k, frame in enumerate(info["keyframes"]):
            path = str(folder / f"{i:03d}_k{k + 1}.png")
            files[path] = _png(frame)
            frames.append(path)
        example = {
            "id": f"{name}/{i}",
            "env": env_name,
            "task_id": task_id,
            "action_text": info["action_text"],
            "label": int(bool(info["solved"])),
            "progress": float(info["progress"]),
            "events": [str(e) for e in info.get("events", [])],
            "observation_text": state.text,
            "initial": str(folder / "initial.png"),
            "annotated": str(folder / "annotated.png"),
            "frames": frames,
            "prefix": list(prefix),
        }
        example["annotation"] = annotator.annotate(example)
        examples.append(Example.model_validate(example).model_dump())
    return examples


def curate_batch(config: CurateConfig, jobs: list[tuple[str, str]]) -> list[tuple[str, str, list[dict], dict[str, bytes]]]:
    """What an executor runs in a worker: curate each (env, task) of the batch."""
    return [(env_name, task_id, *curate_task(config, env_name, task_id)) for env_name, task_id in jobs]


def _task_ids(config: CurateConfig) -> list[tuple[str, str]]:
    jobs = []
    for env_name in config.envs:
        env = registry().make_environment(env_name, **config.env_options.get(env_name, {}))
        try:
            ids = env.task_ids(config.split)
        except KeyError as exc:  # UnknownSplit: its line names the splits the env has
            raise CurateError(str(exc).strip("'\"")) from None
        finally:
            env.close()
        jobs += [(env_name, t) for t in (ids[: config.tasks] if config.tasks else ids)]
    return jobs


def _open_dataset(config: CurateConfig, out: Path, resume: bool) -> None:
    """Create `out`, or check on --resume that it holds a dataset of this very configuration and components
    (provenance.py: each env's and the annotator's distribution, version and options with their defaults)."""
    manifest = out / "manifest.json"
    wanted = {"format": FORMAT, **config.model_dump()}
    components = provenance.record([*(("environments", env, config.env_options.get(env, {})) for env in config.envs),
                                    ("annotators", config.annotator, {})])
    if manifest.exists():
        if not resume:
            raise CurateError(f"{out} already holds a dataset: pass --resume to continue it, or another --out")
        try:
            saved = CurateConfig.model_validate({k: v for k, v in json.loads(manifest.read_text()).items()
                                                 if k != "format"}).model_dump()
        except (OSError, ValueError) as exc:
            raise CurateError(f"{manifest}: unreadable ({str(exc).splitlines()[0]})") from None
        changed = sorted(k for k, v in config.model_dump().items() if saved.get(k) != v)
        if changed:
            raise CurateError(f"--resume with a different configuration ({', '.join(changed)} changed) than {out}")
        if why := provenance.refusal(out, components, "examples", "curate it again into another --out"):
            raise CurateError(why)
        return
    out.mkdir(parents=True, exist_ok=True)
    provenance.write(out, components)
    atomic_write(manifest, json.dumps(wanted, indent=2) + "\n")


def curate(
    config: CurateConfig, out: Path, workers: int = 1, resume: bool = False,
    on_task: Callable[[str, str, int, int], None] | None = None, executor: str = "local",
    executor_options: dict[str, Any] | None = None,
) -> dict[str, int]:
    """Curate a dataset into `out` (resumable) on an executor, built as `icprl bench` builds it (`workers` and the
    executor's own options), in batches of one task; returns counts of tasks, positives and negatives.

    Tasks are written in the split's order, whatever order the workers finish them in: a trainer reads the examples in
    file order, so a dataset whose order followed the workers would train other weights on another machine. A kill
    loses the tasks in flight and those finished behind one of them; what was written is a prefix of that order, so a
    resumed dataset has the same bytes as one curated at once."""
    reg = registry()
    for env_name in config.envs:
        reg.get("environments", env_name)
    reg.get("annotators", config.annotator)
    reg.get("executors", executor)
    jobs = _task_ids(config)
    _open_dataset(config, out, resume)
    done = _finished_tasks(out)
    jobs = [job for job in jobs if job not in done]
    counts = {"tasks": 0, "positives": 0, "negatives": 0}
    total = len(jobs)
    runner = reg.build("executors", executor, workers=workers, **(executor_options or {}))
    if hasattr(runner, "prepare"):
        runner.prepare({"environments": list(config.envs), "annotators": [config.annotator]})
    place = {job: i for i, job in enumerate(jobs)}
    finished: dict[int, tuple[str, str, list[dict], dict[str, bytes]]] = {}
    try:
        for results in runner.run(functools.partial(curate_batch, config), [[job] for job in jobs]):
            for result in results:
                finished[place[result[0], result[1]]] = result
            while counts["tasks"] in finished:  # the next task in the split's order is done: write it
                env_name, task_id, examples, files = finished.pop(counts["tasks"])
                for path, data in files.items():  # images first: an example never names a missing file
                    (out / path).parent.mkdir(parents=True, exist_ok=True)
                    (out / path).write_bytes(data)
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
    finally:
        runner.close()
    return counts


def _finished_tasks(out: Path) -> set[tuple[str, str]]:
    """Tasks recorded as done; examples of unfinished tasks and torn lines (a kill) are dropped from the file."""
    done: set[tuple[str, str]] = set()
    done_path, examples_path = out / "done.jsonl", out / "examples.jsonl"
    if done_path.exists():
        kept = []
        for line in done_path.read_text().splitlines(keepends=True):
            if line.endswith("\n") and line.strip():
                item = json.loads(line)
                done.add((item["env"], item["task_id"]))
                kept.append(line)
        atomic_write(done_path, "".join(kept))  # in the split's order, each with its count, as written
    if examples_path.exists():
        keep = []
        for line in examples_path.read_text().splitlines(keepends=True):
            if line.endswith("\n") and line.strip():
                item = json.loads(line)
                if (item["env"], item["task_id"]) in done:
                    keep.append(line)
        atomic_write(examples_path, "".join(keep))
    return done


def load_examples(data: Path) -> list[Example]:
    """The examples of a curated dataset, validated (a dataset is untrusted input too)."""
    manifest = json.loads((Path(data) / "manifest.json").read_text())
    if manifest.get("format") != FORMAT:
        raise ValueError(f"{data}: not an {FORMAT} dataset (format {manifest.get('format')!r})")
    lines = (Path(data) / "examples.jsonl").read_text().splitlines()
    return [Example.model_validate_json(line) for line in lines if line.strip()]

