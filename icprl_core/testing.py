"""The conformance kit: `check_env_plugin` holds an env to the benchmark's contract, for our envs and third parties'.

It runs gymnasium's `check_env`, then the contract of `icprl_core.protocols.Environment` and `TaskSet`: splits with
unique ids in an order that is the same in another process, `UnknownSplit` and `UnknownTask` for what is not there,
prompts filled for the task in hand (the action format a model is told is the codec's `instructions` for that task,
no `$placeholder` left), a canonical `format`, distinct `neighbors`, an `EnumerableCodec`'s list of actions distinct,
canonical and holding what `sample` draws, MOCK answers that parse or fail as
`InvalidAction`, hostile answers refused quickly and never run, `snapshot()`/`restore()` and the same seed
reproducing an outcome, and every recorded solving play solving. It returns what it checked, or raises
`ConformanceError` listing every failure, one line each.

`bench_records` runs `icprl bench` in a fresh interpreter and returns the records it wrote, for a model plugin's
test that the same seed gives the same records on any number of workers.

`reference_path` finds the reference data of the original simulators (`shared/reference/` beside the repository, or
`$ICPRL_REFERENCE`) so that tests and benchmarks need no machine's absolute path.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from icprl_core.env import act, start
from icprl_core.models import BenchmarkProtocol, DecisionRequest, WorldModelQuery
from icprl_core.prompting import unfilled_placeholders, vla_prompt, wm_prompt
from icprl_core.protocols import EnumerableCodec, InvalidAction
from icprl_core.tasks import UnknownSplit, UnknownTask

HOSTILE_SECONDS = 2.0
MOCK_SAMPLES = 200
MOCK_TOLERANCE = 0.1
SAMPLES_PER_TASK = 8
LISTED_PARSES = 64  # listed actions parsed back per task, spread over the list (Angry Birds lists 9,191)


def bench_records(out: Path, *args: str) -> list[dict[str, Any]]:
    """`icprl bench ARGS --out OUT` in a fresh interpreter, and the episode records it wrote without their timing,
    ordered by env, task and run: what "same seed, same records" compares. A failed bench raises AssertionError with
    the end of its stderr."""
    done = subprocess.run([sys.executable, "-m", "icprl_core", "bench", *args, "--out", str(out)], capture_output=True,
                          text=True, timeout=600, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    if done.returncode != 0:
        raise AssertionError(done.stderr[-2000:])
    records = [json.loads(line) for line in (Path(out) / "episodes.jsonl").read_text().splitlines()]
    for record in records:
        record.pop("timing")
    return sorted(records, key=lambda r: (r["env"], r["task_id"], r["run"]))


class ConformanceError(AssertionError):
    """The env breaks the contract; one line per failure."""


@dataclass
class ConformanceReport:
    env: str
    checks: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def passed(self, what: str) -> None:
        self.checks.append(what)

    def fail(self, what: str) -> None:
        self.failures.append(what)


def hostile_answers(marker: Path) -> list[tuple[str, str]]:
    """(label, text) pairs no env may accept or run; the code ones would create `marker` if evaluated."""
    code = f"__import__('pathlib').Path({str(marker)!r}).touch()"
    return [
        ("python code", code),
        ("code in JSON", json.dumps({"action": code, "angle": code, "index": code})),
        ("huge integer", "9" * 5000),
        ("huge float", "1e999999"),
        ("NaN in JSON", '{"x": NaN, "y": NaN, "time": NaN, "index": NaN}'),
        ("deep nesting", "[" * 200_000 + "]" * 200_000),
        ("deep nesting in an object", '{"x": ' + "[" * 200_000 + "]" * 200_000 + "}"),
        ("huge integer in an object", '{"x": ' + "9" * 5000 + ', "y": 0.5, "r": 0.5, "angle": 1, "power": 1}'),
        ("deep object nesting", '{"a":' * 100_000 + "1" + "}" * 100_000),
        ("megabytes of text", "cut " * 1_000_000),
        ("control bytes", "\x00\x1b[2J\x07\r\x08" * 1000),
        ("empty", ""),
    ]


def check_env_plugin(
    name_or_env: str | Any, tasks: int = 20, splits: Iterable[str] | None = None, options: dict | None = None,
    raise_on_failure: bool = True,
) -> ConformanceReport:
    """Check an env (a registered name, built with `options`, or an env object) against the contract.

    `tasks`: how many tasks of each split (the first N of its fixed order) to reset, prompt and play.
    `splits`: which splits to go through (default: all of them)."""
    from gymnasium.utils.env_checker import check_env

    if isinstance(name_or_env, str):
        from icprl_core.plugins import registry

        env = registry().make_environment(name_or_env, **(options or {}))
        name = name_or_env
    else:
        env, name = name_or_env, getattr(getattr(name_or_env, "protocol", None), "name", type(name_or_env).__name__)
    report = ConformanceReport(name)
    _run(report, "gymnasium check_env", lambda: _gymnasium(check_env, env))
    env.record_keyframes = False  # the checks below compare outcomes, not frames
    _run(report, "splits", lambda: _splits(env, name, splits))
    chosen = list(splits) if splits is not None else list(env.tasks.splits)
    if isinstance(name_or_env, str):
        _run(report, "split order in another process", lambda: _stable_ids(env, name, options or {}, chosen))
    _run(report, "unknown split", lambda: _unknown_split(env, name))
    _run(report, "unknown task", lambda: _unknown_task(env, name))
    seen: set[str] = set()
    for split in chosen:
        try:
            ids = env.task_ids(split)[:tasks]
        except Exception as exc:  # reported by the splits check already
            report.fail(f"split {split!r}: {type(exc).__name__}: {exc}")
            continue
        for task_id in ids:
            if task_id in seen:
                continue
            seen.add(task_id)
            for label, check in TASK_CHECKS:
                _run(report, f"{label} [{split} {task_id}]", lambda: check(env, name, task_id))
    with tempfile.TemporaryDirectory() as scratch:
        marker = Path(scratch) / "executed"
        first = env.task_ids(chosen[0])[0] if chosen and env.task_ids(chosen[0]) else None
        if first is not None:
            _run(report, "hostile answers", lambda: _hostile(env, first, marker))
    env.close()
    if report.failures and raise_on_failure:
        raise ConformanceError(f"{name} breaks the env contract:\n" + "\n".join(report.failures))
    return report


def _run(report: ConformanceReport, what: str, check) -> None:
    try:
        check()
    except Exception as exc:  # every failure is reported, the others still run
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        report.fail(f"{what}: {type(exc).__name__}: {first}"[:500])
    else:
        report.passed(what)


def _fail(message: str) -> None:
    raise ConformanceError(message)


def _gymnasium(check_env, env) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)


def _splits(env, name: str, splits: Iterable[str] | None) -> None:
    names = tuple(env.tasks.splits)
    if "test" not in names:
        _fail(f"{name} has no 'test' split (it has {', '.join(names)})")
    for split in names:
        ids = env.task_ids(split)
        if not ids:
            _fail(f"split {split!r} is empty")
        if len(set(ids)) != len(ids):
            _fail(f"split {split!r} names a task twice")
        if ids != env.task_ids(split):
            _fail(f"split {split!r} changes order between two calls")
        if any(task_id not in env.tasks for task_id in ids):
            _fail(f"split {split!r} names ids the task set does not hold")
    for split in splits or ():
        if split not in names:
            _fail(f"asked to check split {split!r}, which {name} does not have")


def _stable_ids(env, name: str, options: dict, splits: list[str]) -> None:
    here = {split: env.task_ids(split) for split in splits}
    code = (
        "import json, sys\nfrom icprl_core.plugins import registry\n"
        "name, options, splits = json.loads(sys.argv[1])\n"
        "env = registry().make_environment(name, **options)\n"
        "print(json.dumps({s: env.task_ids(s) for s in splits}))\n"
    )
    environ = {**os.environ, "PYTHONHASHSEED": "12345"}
    done = subprocess.run([sys.executable, "-c", code, json.dumps([name, options, splits])], capture_output=True,
                          text=True, env=environ, timeout=600)
    if done.returncode != 0:
        _fail(f"another process could not list the splits: {done.stderr.strip().splitlines()[-1:]}")
    there = json.loads(done.stdout.strip().splitlines()[-1])
    for split in splits:
        if there[split] != here[split]:
            _fail(f"split {split!r} lists other ids, or another order, in another process")


def _unknown_split(env, name: str) -> None:
    try:
        env.task_ids("no-such-split")
    except UnknownSplit as exc:
        if "no-such-split" not in str(exc) or "test" not in str(exc) or "\n" in str(exc):
            _fail(f"UnknownSplit's line should name the split and the env's splits: {exc}")
        return
    except Exception as exc:
        _fail(f"an unknown split raised {type(exc).__name__} ({exc}), not UnknownSplit")
    _fail("an unknown split raised nothing")


def _unknown_task(env, name: str) -> None:
    try:
        env.reset(seed=0, options={"task_id": "no-such-task"})
    except UnknownTask as exc:
        if "no-such-task" not in str(exc):
            _fail(f"UnknownTask's line should name the task: {exc}")
        return
    except Exception as exc:
        _fail(f"an unknown task raised {type(exc).__name__} ({exc}), not UnknownTask")
    _fail("an unknown task reset without an error")


def _request(env, name: str, task_id: str) -> DecisionRequest:
    protocol: BenchmarkProtocol = env.protocol
    return DecisionRequest(env=name, task_id=task_id, protocol=protocol, observation=env.observation, attempt=1,
                           seed=0, codec=env.codec)


def _prompts(env, name: str, task_id: str) -> None:
    env.reset(seed=0, options={"task_id": task_id})
    left = unfilled_placeholders(env.protocol.prompts)
    if left:
        _fail(f"unfilled placeholders after reset: {left}")
    instructions = env.codec.instructions.strip()
    if not instructions:
        _fail("the codec's instructions (the action format a model is told) are empty")
    if env.protocol.prompts.action_format.strip() != instructions:
        _fail("the prompt's action_format is not the codec's instructions for this task")
    request = _request(env, name, task_id)
    policy = vla_prompt(request).text
    if instructions not in policy:
        _fail("the policy prompt does not hold the codec's instructions for this task")
    action = env.codec.format(env.codec.sample(np.random.default_rng(0)))
    model = wm_prompt(WorldModelQuery(request=request, action_text=action)).text
    if action not in model:
        _fail("the world-model prompt does not hold the action it asks about")


def _codec(env, name: str, task_id: str) -> None:
    start(env, task_id, 0)
    codec = env.codec
    rng = np.random.default_rng(1)
    for _ in range(SAMPLES_PER_TASK):
        action = codec.sample(rng)
        text = codec.format(action)
        again = codec.format(codec.parse(text))
        if again != text:
            _fail(f"format(parse(format(a))) != format(a): {text!r} -> {again!r}")
        neighbors = codec.neighbors(action, 12, rng)
        texts = [codec.format(n) for n in neighbors]
        if len(set(texts)) != len(texts):
            _fail(f"neighbors of {text!r} repeat an action")
        if text in texts:
            _fail(f"neighbors of {text!r} include the action itself")
        for other in neighbors:
            d = codec.distance(action, other)
            if not (math.isfinite(d) and d > 0) or abs(d - codec.distance(other, action)) > 1e-9:
                _fail(f"distance({text!r}, {codec.format(other)!r}) = {d}: not a positive, symmetric distance")


def _actions(env, name: str, task_id: str) -> None:
    """An enumerable codec's list in this task: each action once, canonical, and what `sample` draws among them."""
    start(env, task_id, 0)
    codec = env.codec
    if not isinstance(codec, EnumerableCodec):
        return
    texts = [codec.format(a) for a in codec.actions()]
    if not texts:
        _fail("actions() lists no action")
    listed = set(texts)
    if len(listed) != len(texts):
        _fail(f"actions() lists {len(texts)} actions, {len(texts) - len(listed)} of them twice "
              f"(first: {next(t for t, n in Counter(texts).items() if n > 1)!r})")
    for text in texts[:: max(1, len(texts) // LISTED_PARSES)]:
        again = codec.format(codec.parse(text))
        if again != text:
            _fail(f"actions() lists {text!r}, which parses back as {again!r}")
    rng = np.random.default_rng(2)
    for _ in range(SAMPLES_PER_TASK):
        text = codec.format(codec.sample(rng))
        if text not in listed:
            _fail(f"sample drew {text!r}, which actions() does not list")


def _mock(env, name: str, task_id: str) -> None:
    start(env, task_id, 0)
    rng = np.random.default_rng(2)
    invalid = 0
    for _ in range(MOCK_SAMPLES):
        text = env.codec.mock(rng, [])
        try:
            env.codec.parse(text)
        except InvalidAction:
            invalid += 1
    documented = float(getattr(env.codec, "mock_invalid_share", 0.0))
    share = invalid / MOCK_SAMPLES
    if abs(share - documented) > MOCK_TOLERANCE:
        _fail(f"{share:.0%} of MOCK's answers do not parse; the codec documents {documented:.0%} "
              "(`mock_invalid_share`)")


def _replay(env, name: str, task_id: str) -> None:
    """The same seed and actions give the same outcome; snapshot/restore puts the world back exactly."""
    rng = np.random.default_rng(3)
    start(env, task_id, 7)
    texts = [env.codec.format(env.codec.sample(rng)) for _ in range(2)]

    def play(first_only: bool = False) -> list[tuple]:
        start(env, task_id, 7)
        outcomes = []
        for text in texts[:1] if first_only else texts:
            _, terminated, truncated, info = act(env, text)
            outcomes.append(_outcome(info))
            if terminated or truncated:
                break
        return outcomes

    first, second = play(), play()
    if first != second:
        _fail(f"the same seed and actions gave two outcomes: {first[0]} vs {second[0]}")
    start(env, task_id, 7)
    snapshot = env.snapshot()
    before = _outcome(act(env, texts[0])[3])
    env.restore(snapshot)
    after = _outcome(act(env, texts[0])[3])
    if before != after:
        _fail(f"restore() did not put the world back: {before} then {after}")


def _outcome(info: dict[str, Any]) -> tuple:
    return info["valid"], info["solved"], round(float(info["progress"]), 9), tuple(map(str, info.get("events", [])))


def _solutions(env, name: str, task_id: str) -> None:
    for play in env.solutions(task_id):
        start(env, task_id, 0)
        solved = False
        for text in play:
            _, terminated, truncated, info = act(env, text)
            if not info["valid"]:
                _fail(f"recorded solving play {list(play)} has an invalid step {text!r}: {info['error']}")
            solved = info["solved"]
            if terminated or truncated:
                break
        if not solved:
            _fail(f"recorded solving play {list(play)} does not solve the task")


TASK_CHECKS = [("prompts", _prompts), ("codec", _codec), ("actions", _actions), ("mock", _mock), ("replay", _replay),
               ("solutions", _solutions)]


def _hostile(env, task_id: str, marker: Path) -> None:
    start(env, task_id, 0)
    for label, text in hostile_answers(marker):
        started = time.perf_counter()
        try:
            env.codec.parse(text)
        except InvalidAction:
            pass
        except Exception as exc:
            _fail(f"{label}: raised {type(exc).__name__}, not InvalidAction")
        else:
            _fail(f"{label}: accepted as an action")
        seconds = time.perf_counter() - started
        if seconds > HOSTILE_SECONDS:
            _fail(f"{label}: took {seconds:.1f} s to refuse (limit {HOSTILE_SECONDS:g} s)")
        if marker.exists():
            _fail(f"{label}: the answer was executed")
    # the env's own step must refuse them too, and carry on
    start(env, task_id, 0)
    info = act(env, hostile_answers(marker)[0][1])[3]
    if info["valid"]:
        _fail("the env's step accepted python code as an action")


def reference_path(*parts: str, anchor: str | Path | None = None) -> Path | None:
    """`shared/reference/<parts>` of the original simulators' reference data, or None where this machine has none.

    Looked up in `$ICPRL_REFERENCE` (the `reference` folder itself), then in a `shared/reference` folder beside any
    folder above `anchor` (default: this file) or the working directory."""
    candidates = []
    if os.environ.get("ICPRL_REFERENCE"):
        candidates.append(Path(os.environ["ICPRL_REFERENCE"]))
    for origin in (Path(anchor).resolve() if anchor else Path(__file__).resolve(), Path.cwd().resolve()):
        candidates += [folder / "shared" / "reference" for folder in origin.parents]
    for root in candidates:
        path = root.joinpath(*parts)
        if path.exists():
            return path
    return None
