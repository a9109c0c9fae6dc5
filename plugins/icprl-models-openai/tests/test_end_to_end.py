"""Client → loopback server → tiny random Qwen2.5-VL: the `openai` policy and world model playing real episodes,
through a server that fails and rate-limits on purpose, and the `icprl serve` command itself."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from icprl_testenv.env import TossEnv
from openai_scripted_server import ScriptedServer, Step

from icprl_core.agent import Agent
from icprl_core.builtins.mock import MockPolicy
from icprl_core.builtins.scoring import LCBStrategy, PerturbationStrategy
from icprl_core.models import AgentConfig, EpisodeJob, SearchConfig, WorldModelQuery
from icprl_core.runner import drive, play_episode
from icprl_models_openai.policy import OpenAIPolicy
from icprl_models_openai.server import ChatServer
from icprl_models_openai.world_model import OpenAIWorldModel

pytest.importorskip("icprl_models_hf.chat", reason="the server side needs icprl-models-openai[server]")
MAX_TOKENS = 12


@pytest.fixture(scope="module")
def tiny_model_path(tmp_path_factory):
    import torch
    from icprl_models_hf.tiny import save_tiny_qwen

    torch.set_num_threads(1)  # the tests' budget is one core; more threads only contend on a shared machine

    return save_tiny_qwen(tmp_path_factory.mktemp("tiny") / "tiny-qwen", seed=0)


@pytest.fixture(scope="module")
def tiny_server(tiny_model_path):
    from icprl_models_hf.chat import ChatModel

    server = ChatServer(ChatModel(tiny_model_path), "tiny-qwen", 0, max_new_tokens=MAX_TOKENS, batch_wait_s=0.05)
    threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
    yield server
    server.shutdown()
    server.server_close()


def test_policy_and_world_model_answer_through_the_loopback_server(tiny_server, toss_request, tmp_path):
    policy = OpenAIPolicy(base_url=tiny_server.url, model="tiny-qwen", cache=str(tmp_path), max_tokens=MAX_TOKENS)
    answers = policy.propose([toss_request, toss_request.model_copy(update={"seed": 99})], 4)
    assert [len(a) for a in answers] == [4, 4] and all(isinstance(t, str) for a in answers for t in a)
    model = OpenAIWorldModel(base_url=tiny_server.url, model="tiny-qwen", cache=False, max_tokens=MAX_TOKENS)
    queries = [WorldModelQuery(request=toss_request, action_text="Angle: 45, Power: 3", temperature=t, seed=i)
               for i, t in enumerate([0.0, 0.5, 1.0])]
    predictions = model.predict(queries)
    assert len(predictions) == 3 and all(0.0 <= p.p_succ <= 1.0 for p in predictions)
    assert model.predictions == 3 and model.failures == sum(p.failed for p in predictions)  # random model: all fail
    again = OpenAIPolicy(base_url=tiny_server.url, model="tiny-qwen", cache=str(tmp_path), max_tokens=MAX_TOKENS)
    replayed = again.propose([toss_request], 4)
    assert replayed == answers[:1] and again.client.stats.sent == 0
    # the server counts the prompt (its image tokens too) once per request and every sample's tokens
    first = [a.usage for a in answers[0]]
    assert first[0].tokens_in > 100 and first[0].tokens_out <= 4 * MAX_TOKENS and first[1:] == [None] * 3
    assert all(0 < p.usage.tokens_in and p.usage.tokens_out <= MAX_TOKENS for p in predictions)
    assert replayed[0][0].usage.replayed == 1 and replayed[0][0].usage.tokens_in == 0


@pytest.mark.parametrize("strategy", [PerturbationStrategy(), LCBStrategy()], ids=["perturbation", "lcb"])
def test_episodes_run_to_the_end_through_a_server_that_fails_and_rate_limits(tiny_server, strategy, tmp_path):
    """Policy-only episodes of the `openai` policy, then search episodes scored by the `openai` world model (the
    candidates come from MOCK, since a random model never writes a valid action), all through a proxy that answers
    503, 429 and 500 before it forwards to the loopback server."""

    def forward(body):
        reply = httpx.post(tiny_server.url + "/chat/completions", json=body, timeout=120)
        return Step(reply.status_code, reply.json())

    trouble = [Step(503), Step(429, headers={"Retry-After": "0"}), Step(500, "oops"), Step(429)]
    proxy = ScriptedServer(trouble, reply=forward)
    try:
        options = {"base_url": proxy.url, "model": "tiny-qwen", "cache": str(tmp_path), "backoff": 0.01,
                   "max_tokens": MAX_TOKENS}
        policy, world_model = OpenAIPolicy(**options), OpenAIWorldModel(**options)
        config = SearchConfig(samples=3, budget=2, neighbors=1, temperatures=2)
        jobs = [EpisodeJob(env="toss", task_id=t, run=0, seed=5 + i, attempts=2)
                for i, t in enumerate(["toss-01", "toss-02"])]
        only = AgentConfig(policy="openai", history_images=1)
        policy_only = drive([play_episode(TossEnv(), job, Agent(), only) for job in jobs],
                            policy, None)
        full = AgentConfig(world_model="openai", strategy=type(strategy).__name__, history_images=1)
        one_attempt = [job.model_copy(update={"attempts": 1}) for job in jobs]
        searched = drive([play_episode(TossEnv(), job, Agent(strategy, config), full) for job in one_attempt],
                         MockPolicy(), world_model)
    finally:
        proxy.stop()
    records = policy_only + searched
    assert all(not isinstance(r, BaseException) for r in records), records
    assert all(r.attempts_used == 2 for r in policy_only)  # a random model's answers are invalid; each uses an attempt
    assert all(s["world_model_queries"] > 0 for r in searched for a in r.attempts for s in a.search)
    assert world_model.predictions > 0 and world_model.failures == world_model.predictions
    assert policy.client.stats.retries + world_model.client.stats.retries == len(trouble)


def test_a_seeded_request_gets_the_same_answers_alone_and_batched(tiny_model_path):
    from icprl_models_hf.chat import ChatModel

    server = ChatServer(ChatModel(tiny_model_path), "tiny-qwen", 0, max_batch=4, max_new_tokens=MAX_TOKENS,
                        batch_wait_s=1.0)
    threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
    try:
        def ask(text: str, seed: int) -> list[str]:
            body = {"model": "tiny-qwen", "messages": [{"role": "user", "content": text}], "n": 3, "seed": seed,
                    "temperature": 1.0}
            choices = httpx.post(server.url + "/chat/completions", json=body, timeout=120).json()["choices"]
            return [c["message"]["content"] for c in choices]

        alone = ask("Angle?", 7)
        asked = [("a longer question about the power", 1), ("Angle?", 7), ("which?", 2)]
        with ThreadPoolExecutor(3) as pool:
            batched = list(pool.map(lambda a: ask(*a), asked))
        assert server.batcher.batches[-1] == 3  # the three were generated together
        assert batched[1] == alone and len(set(alone)) > 1
    finally:
        server.shutdown()
        server.server_close()


def test_a_generation_over_its_time_budget_is_cut_with_finish_reason_length(tiny_model_path):
    from icprl_models_hf.chat import ChatModel

    from icprl_models_openai.limits import Limits

    server = ChatServer(ChatModel(tiny_model_path), "tiny-qwen", 0, max_new_tokens=20_000,
                        limits=Limits(max_request_s=0.3, max_request_tokens=20_000))
    threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
    try:
        body = {"model": "tiny-qwen", "messages": [{"role": "user", "content": "Angle?"}], "max_tokens": 20_000,
                "temperature": 0.0}
        start = time.perf_counter()
        reply = httpx.post(server.url + "/chat/completions", json=body, timeout=120)
        assert time.perf_counter() - start < 2.0 and reply.status_code == 200
        assert reply.json()["choices"][0]["finish_reason"] == "length"
        assert server.batcher.model.model.generation_config.max_time is None  # restored for other callers
    finally:
        server.shutdown()
        server.server_close()


def test_icprl_serve_serves_the_model_on_loopback(tiny_model_path):
    command = [sys.executable, "-m", "icprl_core", "serve", "--model", str(tiny_model_path), "--port", "0",
               "--max-new-tokens", str(MAX_TOKENS), "--threads", "1"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                               env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        line = process.stdout.readline()  # "serving tiny-qwen at http://127.0.0.1:PORT/v1 ..."
        assert line.startswith("serving tiny-qwen at http://127.0.0.1:"), line
        url = line.split()[3]
        assert httpx.get(url + "/models", timeout=30).json()["data"][0]["id"] == "tiny-qwen"
        body = {"model": "tiny-qwen", "messages": [{"role": "user", "content": "Angle?"}], "n": 2, "seed": 1}
        reply = httpx.post(url + "/chat/completions", json=body, timeout=120).json()
        choices, usage = reply["choices"], reply["usage"]
        assert len(choices) == 2 and all(isinstance(c["message"]["content"], str) for c in choices)
        assert usage["prompt_tokens"] > 0 and 0 <= usage["completion_tokens"] <= 2 * MAX_TOKENS
        assert usage["total_tokens"] == usage["prompt_tokens"] + usage["completion_tokens"]
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_icprl_serve_explains_a_missing_model_folder(tmp_path):
    result = subprocess.run([sys.executable, "-m", "icprl_core", "serve", "--model", str(tmp_path / "none")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode != 0 and "does not exist" in result.stderr
