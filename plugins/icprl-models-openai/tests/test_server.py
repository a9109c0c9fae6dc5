"""The loopback chat server's protocol: requests to prompts, batching, OpenAI-shaped errors, loopback only.

The model here is a small recording generator (no torch), so these tests are about the server; the end-to-end tests
run it with the tiny Qwen2.5-VL.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import httpx
import numpy as np
import pytest

from icprl_core.models import Answer, Usage
from icprl_core.prompting import Prompt, PromptImage
from icprl_models_openai.client import ChatClient
from icprl_models_openai.messages import to_messages
from icprl_models_openai.server import ChatServer


class RecordingGenerator:
    """Answers `<text> #j @t` for sample j at temperature t and remembers every call; raises on request."""

    def __init__(self) -> None:
        self.calls: list[dict] = []
        self.lock = threading.Lock()

    def generate(self, prompts, n, temperature, top_p, max_new_tokens, seeds=None):
        with self.lock:
            self.calls.append({"prompts": list(prompts), "n": n, "temperature": list(temperature), "top_p": top_p,
                               "max_new_tokens": max_new_tokens, "seeds": seeds})
        if any("overflow" in p.text for p in prompts):
            raise ValueError("prompt exceeds the context")
        if any("crash" in p.text for p in prompts):
            raise RuntimeError("CUDA out of memory")
        return [[f"{p.text} #{j} @{t}" for j in range(n)] for p, t in zip(prompts, temperature)]


@pytest.fixture()
def served(chat_servers):
    def start(**options):
        model = RecordingGenerator()
        return chat_servers(model, **options), model

    return start


def _body(text="hello", **extra):
    return {"model": "tiny", "messages": [{"role": "user", "content": text}], **extra}


def test_a_prompt_with_images_crosses_the_wire_unchanged(served):
    server, model = served()
    pixels = np.random.default_rng(0).integers(0, 256, (20, 30, 3), dtype=np.uint8)
    prompt = Prompt(system="sys", text="which cell?", images=[PromptImage(label="the current scene", pixels=pixels)])
    body = {"model": "tiny", "messages": to_messages(prompt), "n": 2, "temperature": 0.5, "top_p": 0.9,
            "max_tokens": 7, "seed": 11}
    response = ChatClient(server.url).complete(body)
    assert [c["message"]["content"] for c in response["choices"]] == ["which cell? #0 @0.5", "which cell? #1 @0.5"]
    assert response["model"] == "tiny" and response["object"] == "chat.completion"
    (call,) = model.calls
    (got,) = call["prompts"]
    assert (got.system, got.text, got.images[0].label) == ("sys", "which cell?", "the current scene")
    assert np.array_equal(got.images[0].pixels, pixels) and got.images[0].keep
    assert (call["n"], call["top_p"], call["max_new_tokens"], call["seeds"]) == (2, 0.9, 7, [11])


def test_requests_that_arrive_together_are_generated_together_at_their_own_temperatures(served):
    server, model = served(max_batch=4, batch_wait_s=2.0)
    with ThreadPoolExecutor(4) as pool:
        replies = list(pool.map(lambda t: httpx.post(server.url + "/chat/completions",
                                                     json=_body(f"q{t}", temperature=t), timeout=30),
                                [0.1, 0.4, 0.7, 1.0]))
    assert [r.json()["choices"][0]["message"]["content"] for r in replies] == [
        "q0.1 #0 @0.1", "q0.4 #0 @0.4", "q0.7 #0 @0.7", "q1.0 #0 @1.0"]
    assert server.batcher.batches == [4] and sorted(model.calls[0]["temperature"]) == [0.1, 0.4, 0.7, 1.0]


def test_the_token_limit_is_capped_by_the_server(served):
    server, model = served(max_new_tokens=16)
    ChatClient(server.url).complete(_body(max_tokens=1000))
    ChatClient(server.url).complete(_body(max_completion_tokens=5))
    assert [c["max_new_tokens"] for c in model.calls] == [16, 5]


@pytest.mark.parametrize(
    "body, status, message",
    [
        ("not json", 400, "not JSON"),
        ({"model": "tiny"}, 400, "messages"),
        (_body(n=0), 400, "n"),
        (_body(temperature=3), 400, "temperature"),
        (_body(stream=True), 400, "streaming"),
        ({"model": "tiny", "messages": [{"role": "assistant", "content": "hi"}]}, 400, "only system and user"),
        ({"model": "tiny", "messages": [{"role": "user", "content": [
            {"type": "image_url", "image_url": {"url": "http://example.com/a.png"}}]}]}, 400, "base64 data URL"),
        ({"model": "tiny", "messages": [{"role": "user", "content": [
            {"type": "image_url", "image_url": {"url": "data:image/png;base64,AAAA"}}]}]}, 400, "readable image"),
        (_body("overflow"), 400, "exceeds the context"),
        (_body("crash"), 500, "CUDA out of memory"),
    ],
)
def test_bad_requests_get_openai_shaped_errors_and_the_server_goes_on(served, body, status, message):
    server, _ = served()
    kwargs = {"content": body} if isinstance(body, str) else {"json": body}
    reply = httpx.post(server.url + "/chat/completions", timeout=30, **kwargs)
    assert reply.status_code == status
    error = reply.json()["error"]
    assert message in error["message"] and error["type"] == ("server_error" if status == 500 else "invalid_request_error")
    assert ChatClient(server.url).complete(_body())["choices"]


def test_one_bad_prompt_does_not_fail_the_requests_batched_with_it(served):
    server, _ = served(max_batch=3, batch_wait_s=2.0)
    with ThreadPoolExecutor(3) as pool:
        replies = list(pool.map(lambda text: httpx.post(server.url + "/chat/completions", json=_body(text),
                                                        timeout=30), ["a", "overflow", "b"]))
    assert [r.status_code for r in replies] == [200, 400, 200]


def test_it_listens_on_loopback_only_and_lists_its_model(served):
    server, _ = served()
    assert server.server_address[0] == "127.0.0.1"
    assert httpx.get(server.url + "/models").json()["data"][0]["id"] == "tiny"
    assert httpx.get(server.url.removesuffix("/v1") + "/health").json() == {"status": "ok"}
    assert httpx.get(server.url + "/nothing").status_code == 404


def test_an_image_too_large_to_decode_is_refused_before_it_is_allocated(served):
    import base64
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.new("L", (5000, 5000)).save(buffer, format="PNG")  # compresses to a few KB, 25 M pixels decoded
    url = "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode()
    server, model = served()
    body = {"model": "tiny", "messages": [{"role": "user", "content": [{"type": "image_url", "image_url": {"url": url}}]}]}
    reply = httpx.post(server.url + "/chat/completions", json=body, timeout=30)
    assert reply.status_code == 400 and "over the limit" in reply.json()["error"]["message"] and not model.calls


class CountingGenerator(RecordingGenerator):
    """The recording generator's replies as `Answer`s counting tokens: the prompt's words on each prompt's first
    reply, j + 1 generated tokens for reply j."""

    def generate(self, prompts, n, temperature, top_p, max_new_tokens, seeds=None):
        replies = super().generate(prompts, n, temperature, top_p, max_new_tokens, seeds)
        return [[Answer(text, Usage(tokens_in=len(p.text.split()) if j == 0 else 0, tokens_out=j + 1))
                 for j, text in enumerate(texts)] for p, texts in zip(prompts, replies)]


@pytest.fixture()
def counting():
    server = ChatServer(CountingGenerator(), "tiny", 0)
    threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True).start()
    yield server
    server.shutdown()
    server.server_close()


def test_every_completion_reports_usage_as_the_model_counted_it(served, counting):
    server, _ = served()
    plain = ChatClient(server.url).complete(_body("a b c", n=2))
    assert plain["usage"] == {"prompt_tokens": 0, "completion_tokens": 0, "total_tokens": 0}  # a model counting none
    response = ChatClient(counting.url).complete(_body("one two three four", n=3))
    assert response["usage"] == {"prompt_tokens": 4, "completion_tokens": 1 + 2 + 3, "total_tokens": 10}


def test_the_official_openai_client_reads_the_usage(counting):
    openai = pytest.importorskip("openai", reason="the official openai client is not installed")
    client = openai.OpenAI(base_url=counting.url, api_key="unused", max_retries=0)
    completion = client.chat.completions.create(model="tiny", messages=[{"role": "user", "content": "x y"}], n=2)
    assert completion.choices[1].message.content == "x y #1 @1.0"
    usage = completion.usage
    assert (usage.prompt_tokens, usage.completion_tokens, usage.total_tokens) == (2, 1 + 2, 5)
