"""The `openai` policy: what it sends, how it splits n samples, its configuration, and resuming from the cache."""

from __future__ import annotations

import numpy as np
import pytest
from icprl_testenv.env import TossEnv
from openai_scripted_server import Step, completion

from icprl_core.agent import Agent
from icprl_core.models import AgentConfig, EpisodeJob, SearchConfig
from icprl_core.plugins import RegistryError, registry
from icprl_core.prompting import vla_prompt
from icprl_core.runner import drive, play_episode
from icprl_models_openai.client import APIError
from icprl_models_openai.messages import from_messages
from icprl_models_openai.policy import OpenAIPolicy


def test_a_request_carries_the_prompt_its_images_and_the_sampling(scripted, toss_request, tmp_path):
    server = scripted()
    policy = OpenAIPolicy(base_url=server.url, model="tiny", cache=str(tmp_path), temperature=0.7, top_p=0.95)
    answers = policy.propose([toss_request], 3)
    assert answers == [[f"seed 1234 choice {i}" for i in range(3)]]
    (body,) = server.bodies
    assert (body["model"], body["n"], body["seed"], body["temperature"], body["top_p"]) == ("tiny", 3, 1234, 0.7, 0.95)
    sent, expected = from_messages(body["messages"]), vla_prompt(toss_request)
    assert (sent.system, sent.text) == (expected.system, expected.text)
    assert [im.label for im in sent.images] == [im.label for im in expected.images]
    for got, want in zip(sent.images, expected.images):
        assert np.array_equal(got.pixels, want.pixels)  # lossless PNG: the model sees the exact pixels
    assert body["messages"][1]["content"][1]["image_url"]["url"].startswith("data:image/png;base64,")


def test_history_images_beyond_the_limit_are_dropped_oldest_first_never_the_observation(scripted, toss_request):
    server = scripted()
    OpenAIPolicy(base_url=server.url, model="tiny", cache=False, max_images=3).propose([toss_request], 1)
    labels = [im.label for im in from_messages(server.bodies[0]["messages"]).images]
    assert labels == ["the current scene", "the current scene, annotated", "attempt 1, frame 2 after the action"]


def test_n_samples_are_asked_in_chunks_of_max_choices_each_with_its_own_seed(scripted, toss_request):
    server = scripted()
    answers = OpenAIPolicy(base_url=server.url, model="tiny", cache=False, max_choices=3).propose([toss_request], 7)
    assert sorted((b["n"], b["seed"]) for b in server.bodies) == [(1, 1236), (3, 1234), (3, 1235)]
    assert len(answers[0]) == 7 and answers[0][:3] == [f"seed 1234 choice {i}" for i in range(3)]


def test_a_server_that_ignores_n_is_a_clear_error(scripted, toss_request):
    server = scripted(reply=lambda body: Step(body=completion(["only one"])))
    with pytest.raises(APIError, match="max_choices=1"):
        OpenAIPolicy(base_url=server.url, model="tiny", cache=False).propose([toss_request], 4)


def test_a_refusal_without_text_is_an_empty_answer(scripted, toss_request):
    refusal = {"choices": [{"index": 0, "message": {"role": "assistant", "content": None, "refusal": "no"}}]}
    server = scripted(reply=lambda body: Step(body=refusal))
    assert OpenAIPolicy(base_url=server.url, model="tiny", cache=False).propose([toss_request], 1) == [[""]]


def test_configuration_comes_from_options_or_the_environment_and_the_key_only_from_the_environment(
    scripted, toss_request, monkeypatch
):
    server = scripted()
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    monkeypatch.delenv("ICPRL_OPENAI_MODEL", raising=False)
    with pytest.raises(ValueError, match="OPENAI_BASE_URL"):
        OpenAIPolicy(model="tiny", cache=False)
    with pytest.raises(ValueError, match="ICPRL_OPENAI_MODEL"):
        OpenAIPolicy(base_url=server.url, cache=False)
    with pytest.raises(RegistryError, match="bad options"):
        registry().build("policies", "openai", base_url=server.url, model="tiny", api_key="sk-in-an-option")
    monkeypatch.setenv("OPENAI_BASE_URL", server.url)
    monkeypatch.setenv("ICPRL_OPENAI_MODEL", "from-env")
    monkeypatch.setenv("MY_KEY", "sk-env")
    registry().build("policies", "openai", cache=False, api_key_env="MY_KEY").propose([toss_request], 1)
    assert server.bodies[0]["model"] == "from-env"
    assert server.headers_seen[0]["Authorization"] == "Bearer sk-env"


def _episodes(policy, tasks=("toss-01", "toss-02", "toss-03")):
    jobs = [EpisodeJob(env="toss", task_id=t, run=0, seed=100 + i, attempts=3) for i, t in enumerate(tasks)]
    named = AgentConfig(policy="openai", history_images=2)
    gens = [play_episode(TossEnv(), job, Agent(config=SearchConfig()), named) for job in jobs]
    return drive(gens, policy, None)


def test_an_interrupted_run_resumed_from_the_cache_repeats_no_answered_request(scripted, tmp_path):
    """A first run dies when its server goes away after 4 answers; the rerun (new policy, new server, same cache)
    sends only the requests that were never answered, and both runs end with the same actions."""
    wrong = Step(body=completion(["Angle: 15, Power: 1"]))
    dying = scripted([wrong] * 4 + [Step(400, {"error": {"message": "gone"}})] * 20)
    first = _episodes(OpenAIPolicy(base_url=dying.url, model="tiny", cache=str(tmp_path), concurrency=1))
    assert all(isinstance(r, APIError) for r in first)  # every episode of the batch was cut off
    dying.stop()
    healthy = scripted(reply=lambda body: wrong, port=dying.server_address[1])  # the server back at its address
    resumed = _episodes(OpenAIPolicy(base_url=healthy.url, model="tiny", cache=str(tmp_path)))
    assert all(r.attempts_used == 3 and not r.solved for r in resumed)
    assert not any(b in healthy.bodies for b in dying.bodies[:4])
    assert len(healthy.bodies) == 9 - 4  # 3 episodes x 3 attempts, 4 of them paid for before the interruption
    healthy.stop()
    fresh = scripted(reply=lambda body: wrong, port=dying.server_address[1])
    _episodes(OpenAIPolicy(base_url=fresh.url, model="tiny", cache=str(tmp_path)))
    assert fresh.bodies == []  # a finished run repeated costs nothing


def test_sampling_options_set_to_null_are_left_out_for_models_that_refuse_them(scripted, toss_request):
    server = scripted()
    policy = OpenAIPolicy(base_url=server.url, model="o3", cache=False, temperature=None, top_p=None, max_tokens=None,
                          extra_body={"max_completion_tokens": 4000})
    policy.propose([toss_request], 1)
    (body,) = server.bodies
    assert not {"temperature", "top_p", "max_tokens"} & set(body) and body["max_completion_tokens"] == 4000
