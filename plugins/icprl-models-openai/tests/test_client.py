"""The chat client against servers on 127.0.0.1 that fail, rate-limit, stall and break on purpose."""

from __future__ import annotations

import json

import pytest
from openai_scripted_server import Step, completion

from icprl_models_openai import client as client_module
from icprl_models_openai.cache import ResponseCache
from icprl_models_openai.client import APIError, ChatClient

BODY = {"model": "m", "messages": [{"role": "user", "content": "hi"}], "seed": 1}


@pytest.fixture()
def sleeps(monkeypatch):
    """Backoff sleeps are recorded instead of slept, so the tests are quick and can read the delays."""
    recorded: list[float] = []
    monkeypatch.setattr(client_module, "sleep", recorded.append)
    return recorded


def test_rate_limits_and_server_errors_are_retried_until_an_answer(scripted, sleeps):
    server = scripted([Step(500), Step(503, {"error": {"message": "overloaded"}}), Step(429, headers={"Retry-After": "7"})])
    chat = ChatClient(server.url, backoff=1.0, max_backoff=60)
    response = chat.complete(BODY)
    assert response["choices"][0]["message"]["content"] == "seed 1 choice 0"
    assert len(server.bodies) == 4 and all(b == BODY for b in server.bodies)
    assert (chat.stats.sent, chat.stats.retries) == (4, 3)
    assert 0.5 <= sleeps[0] <= 1.0 and 1.0 <= sleeps[1] <= 2.0  # exponential backoff with jitter
    assert sleeps[2] == 7.0  # the server's Retry-After wins


def test_backoff_never_exceeds_its_cap(scripted, sleeps):
    server = scripted([Step(429, headers={"Retry-After": "3600"}), Step(502), Step(502)])
    ChatClient(server.url, backoff=10.0, max_backoff=15.0).complete(BODY)
    assert sleeps[0] == 15.0 and all(s <= 15.0 for s in sleeps)


def test_a_server_that_keeps_failing_is_given_up_after_max_retries(scripted, sleeps):
    server = scripted([Step(503)] * 10)
    chat = ChatClient(server.url, max_retries=2)
    with pytest.raises(APIError, match=r"HTTP 503.*after 3 tries") as caught:
        chat.complete(BODY)
    assert caught.value.status == 503 and len(server.bodies) == 3


def test_a_client_error_is_not_retried_and_names_the_server_message(scripted, sleeps):
    server = scripted([Step(400, {"error": {"message": "model 'x' does not exist"}})])
    with pytest.raises(APIError, match="model 'x' does not exist") as caught:
        ChatClient(server.url).complete(BODY)
    assert caught.value.status == 400 and len(server.bodies) == 1 and sleeps == []


def test_a_reply_that_is_not_a_chat_completion_is_retried(scripted, sleeps):
    server = scripted([Step(200, "<html>gateway</html>"), Step(200, {"unexpected": True})])
    assert ChatClient(server.url).complete(BODY)["choices"]
    assert len(server.bodies) == 3


def test_a_stalled_request_times_out_and_is_retried(scripted, sleeps):
    server = scripted([Step(delay=3.0)])
    chat = ChatClient(server.url, timeout=0.3)
    assert chat.complete(BODY)["choices"][0]["message"]["content"] == "seed 1 choice 0"
    assert len(server.bodies) == 2


def test_an_unreachable_server_fails_clearly(sleeps):
    chat = ChatClient("http://127.0.0.1:9/v1", max_retries=1, timeout=2)  # port 9 (discard) is closed here
    with pytest.raises(APIError, match="ConnectError.*after 2 tries") as caught:
        chat.complete(BODY)
    assert caught.value.status is None


def test_many_requests_are_in_flight_together_up_to_the_limit(scripted):
    server = scripted(delay=0.2)
    chat = ChatClient(server.url, concurrency=4)
    bodies = [dict(BODY, seed=s) for s in range(12)]
    responses = chat.complete_many(bodies)
    assert [r["choices"][0]["message"]["content"] for r in responses] == [f"seed {s} choice 0" for s in range(12)]
    assert 1 < server.max_in_flight <= 4


def test_the_cache_answers_a_repeated_request_without_sending_it(scripted, tmp_path):
    server = scripted()
    first = ChatClient(server.url, cache=ResponseCache(tmp_path))
    answer = first.complete(BODY)
    again = ChatClient(server.url, cache=ResponseCache(tmp_path))  # a new process, the same cache folder
    assert again.complete(BODY) == answer and again.stats.cache_hits == 1 and again.stats.sent == 0
    again.complete(dict(BODY, seed=2))  # any change to the request is a new request
    assert len(server.bodies) == 2


def test_a_failed_request_does_not_lose_the_answers_of_its_batch(scripted, tmp_path, sleeps):
    def reply(body):
        return Step(400, {"error": {"message": "too long"}}) if body["seed"] == 1 else Step(body=completion(["ok"]))

    server = scripted(reply=reply)
    bodies = [dict(BODY, seed=s) for s in range(4)]
    with pytest.raises(APIError, match="too long"):
        ChatClient(server.url, cache=ResponseCache(tmp_path), concurrency=4).complete_many(bodies)
    resumed = ChatClient(server.url, cache=ResponseCache(tmp_path))
    with pytest.raises(APIError):
        resumed.complete_many(bodies)
    assert resumed.stats.cache_hits == 3 and resumed.stats.sent == 1
    assert sorted(b["seed"] for b in server.bodies) == [0, 1, 1, 2, 3]


def test_the_key_is_sent_as_a_bearer_token_and_never_cached(scripted, tmp_path):
    server = scripted()
    ChatClient(server.url, api_key="sk-secret-123", cache=ResponseCache(tmp_path)).complete(BODY)
    assert server.headers_seen[0]["Authorization"] == "Bearer sk-secret-123"
    stored = [p.read_text() for p in tmp_path.rglob("*.json")]
    assert len(stored) == 1 and "sk-secret" not in stored[0] and json.loads(stored[0])["choices"]


def test_an_unreadable_cache_entry_is_a_miss(scripted, tmp_path):
    server = scripted()
    ChatClient(server.url, cache=ResponseCache(tmp_path)).complete(BODY)
    (entry,) = tmp_path.rglob("*.json")
    entry.write_text("{torn")
    assert ChatClient(server.url, cache=ResponseCache(tmp_path)).complete(BODY)["choices"]
    assert len(server.bodies) == 2
