"""`icprl bench` with the `openai` policy, killed mid-run and resumed: no request that was answered is sent again, and
the answers read back from the cache count as replayed, not as new tokens."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from openai_scripted_server import Step, completion

from icprl_core.models import Usage, total_usage
from icprl_core.plugins import registry
from icprl_models_openai.client import response_usage

if "phyre" not in registry().names("environments"):
    pytest.skip("the bench command needs the phyre env installed (icprl-envs-phyre)", allow_module_level=True)
TASKS, ATTEMPTS = 3, 3
WRONG = Step(body=completion(["I do not know."]))  # never parses, so every episode uses all its attempts


def _bench(url, out, cache, *extra):
    command = [sys.executable, "-m", "icprl_core", "bench", "--env", "phyre", "--tasks", str(TASKS), "--attempts",
               str(ATTEMPTS), "--batch-size", "1", "--policy", "openai", "--model", "m", "--out", str(out),
               "--policy-option", f"base_url={url}", "--policy-option", f"cache={cache}", *extra]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OPENAI_", "ICPRL_OPENAI_"))}
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)


def test_a_bench_run_killed_mid_way_and_resumed_pays_for_no_answer_twice(scripted, tmp_path):
    release = threading.Event()

    def answer_five_then_hang(body):
        if len(first.bodies) > 5:
            release.wait(60)  # the sixth request is in flight when the run is killed
        return WRONG

    first = scripted(reply=answer_five_then_hang)
    out, cache = tmp_path / "run", tmp_path / "cache"
    run = _bench(first.url, out, cache)
    deadline = time.monotonic() + 120
    while len(first.bodies) < 6 and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.05)
    assert len(first.bodies) == 6, run.stderr.read() if run.poll() is not None else "no sixth request in time"
    run.send_signal(signal.SIGKILL)
    run.wait(timeout=30)
    release.set()
    first.stop()
    lines = (out / "episodes.jsonl").read_text().split("\n")[:-1]  # complete lines only
    before = [json.loads(line) for line in lines]
    second = scripted(reply=lambda body: WRONG, port=first.server_address[1])  # the API back at the same address
    resumed = _bench(second.url, out, cache, "--resume")
    assert resumed.wait(timeout=180) == 0, resumed.stderr.read()
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(records) == TASKS and sum(r["attempts_used"] for r in records) == TASKS * ATTEMPTS
    assert not any(body in second.bodies for body in first.bodies[:5])  # answered once, never again
    assert len(second.bodies) == TASKS * ATTEMPTS - 5  # the unanswered sixth and the rest, each sent once

    def spent(episodes):
        return total_usage(Usage.model_validate(a["usage"]) for r in episodes for a in r["attempts"]) or Usage()

    (summary,) = json.loads((out / "summary.json").read_text()).values()
    resumed_anew = total_usage(response_usage({"usage": u}) for u in second.reported)
    answered_before = sum(r["attempts_used"] for r in before)  # one request per attempt
    assert spent(before).replayed == 0 and spent(before).tokens_in > 0
    assert Usage.model_validate(summary["usage"]) == spent(before) + resumed_anew + Usage(replayed=5 - answered_before)
    assert spent(records) == Usage.model_validate(summary["usage"])
