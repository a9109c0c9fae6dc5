"""`icprl serve` under hostile requests: each refused at once (within 1 s) with the right status in OpenAI's error
shape naming its limit, the queue bounded, each request's time budget kept, no traceback in the log, and the server
healthy afterwards. Loopback only; the model is a small generator without torch (`test_end_to_end.py` checks the cut
on the tiny Qwen2.5-VL)."""

from __future__ import annotations

import base64
import io
import json
import logging
import socket
import struct
import threading
import time
import zlib
from types import SimpleNamespace

import httpx
import pytest
from PIL import Image

from icprl_models_openai.client import ChatClient
from icprl_models_openai.limits import image_size

FAST_S = 1.0  # every refusal must come back within this


class Generator:
    """Answers `ok` per sample; `gate` (an Event) holds each call until set; `tokens_per_char` gives it a tokenizer
    and a context, as `ChatModel` has."""

    def __init__(self, gate: threading.Event | None = None, context: int | None = None) -> None:
        self.calls: list[dict] = []
        self.gate = gate
        if context is not None:
            self.max_context = context
            self.tokenizer = SimpleNamespace(backend_tokenizer=SimpleNamespace(
                encode=lambda text, add_special_tokens=False: SimpleNamespace(ids=text.split())))

    def generate(self, prompts, n, temperature, top_p, max_new_tokens, seeds=None):
        self.calls.append({"prompts": prompts, "max_new_tokens": max_new_tokens})
        if self.gate is not None:
            self.gate.wait(30)
        return [["ok"] * n for _ in prompts]


class CuttableGenerator(Generator):
    """Generates for `seconds` unless its `max_time` comes first (as transformers' MaxTimeCriteria does)."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.seconds = seconds

    def generate(self, prompts, n, temperature, top_p, max_new_tokens, seeds=None, max_time=None):
        self.calls.append({"max_time": max_time})
        time.sleep(min(self.seconds, max_time if max_time is not None else self.seconds))
        return [["partial"] * n for _ in prompts]


@pytest.fixture(autouse=True)
def no_tracebacks(caplog):
    caplog.set_level(logging.INFO)
    yield
    assert not [r for r in caplog.records if r.exc_info], "a traceback reached the log"


@pytest.fixture()
def served(chat_servers):
    def start(model=None, **options):
        model = model or Generator()
        return chat_servers(model, **options), model

    return start


def _body(content="hello", **extra):
    return {"model": "tiny", "messages": [{"role": "user", "content": content}], **extra}


def _image_part(url):
    return {"type": "image_url", "image_url": {"url": url}}


def _png_url(width=4, height=3):
    buffer = io.BytesIO()
    Image.new("RGB", (width, height)).save(buffer, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode()


def _bomb_png(side=16_000):
    """A 1-bit grayscale PNG of side × side pixels, all black: about 40 KB that PIL would decode to side² pixels."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    row = b"\x00" * (1 + side // 8)  # filter byte + the row's bits
    packer = zlib.compressobj(9)
    data = b"".join(packer.compress(row * 1000) for _ in range(side // 1000)) + packer.flush()
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", side, side, 1, 0, 0, 0, 0))
            + chunk(b"IDAT", data) + chunk(b"IEND", b""))


def _post(server, body=None, *, content=None, **kwargs):
    """POST and assert the answer came within FAST_S; the reply."""
    start = time.perf_counter()
    if content is None:
        content = json.dumps(body).encode()
    reply = httpx.post(server.url + "/chat/completions", content=content,
                       headers={"Content-Type": "application/json"}, timeout=30, **kwargs)
    elapsed = time.perf_counter() - start
    assert elapsed < FAST_S, f"answered after {elapsed:.2f} s"
    return reply


def _refused(reply, status, *words):
    assert reply.status_code == status, reply.text
    error = reply.json()["error"]
    assert error["code"] == status and error["type"] == "invalid_request_error"
    for word in words:
        assert word in error["message"], error["message"]
    return error["message"]


def _healthy(server):
    assert httpx.get(server.url.removesuffix("/v1") + "/health", timeout=5).json() == {"status": "ok"}
    reply = httpx.post(server.url + "/chat/completions", json=_body(), timeout=5)
    assert reply.status_code == 200 and reply.json()["choices"][0]["message"]["content"] == "ok"


def _raw_exchange(server, data: bytes, *, close_write=True, timeout=5.0) -> tuple[int, dict, float]:
    """Send raw bytes on a fresh connection; (status, the JSON body, seconds until the answer)."""
    start = time.perf_counter()
    with socket.create_connection(server.server_address, timeout=timeout) as sock:
        sock.sendall(data)
        if close_write:
            sock.shutdown(socket.SHUT_WR)
        received = b""
        while b"\r\n\r\n" not in received or len(received.split(b"\r\n\r\n", 1)[1]) < _length(received):
            piece = sock.recv(65536)
            if not piece:
                break
            received += piece
    elapsed = time.perf_counter() - start
    head, _, payload = received.partition(b"\r\n\r\n")
    return int(head.split()[1]), json.loads(payload[:_length(received)]), elapsed


def _length(received: bytes) -> int:
    for line in received.split(b"\r\n\r\n", 1)[0].split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == b"content-length":
            return int(value)
    return 0


# ---- the table, row by row ----------------------------------------------------------------------------------
def test_a_body_that_is_not_json(served):
    server, model = served()
    _refused(_post(server, content=b"not json{"), 400, "not JSON")
    _refused(_post(server, content=b"\xff\xfe\x00"), 400, "not JSON")
    assert not model.calls
    _healthy(server)


def test_json_nested_100000_deep_is_refused_before_parsing(served):
    server, model = served()
    _refused(_post(server, content=b"[" * 100_000 + b"]" * 100_000), 400, "nesting depth limit of 32")
    _refused(_post(server, content=b'{"messages": ' + b"[" * 500 + b"]" * 500 + b"}"), 400, "nesting depth")
    _refused(_post(server, content=b"[" + b"[]," * 20_000 + b"[]]"), 400, "objects and arrays")
    deep_in_a_string = _body("[" * 100)  # brackets quoted in a prompt count too: the bound is on the bytes
    assert _post(server, deep_in_a_string).status_code == 400
    assert _post(server, _body("[[x]] " * 10)).status_code == 200
    _healthy(server)


def test_a_depth_limit_set_past_the_decoder_s_is_refused_at_the_decoder_s(served):
    server, model = served(max_json_depth=100_000)
    _refused(_post(server, content=b"[" * 300 + b"]" * 300), 400, "nested too deeply (300 brackets deep; at most 256)")
    assert not model.calls
    _healthy(server)


def test_a_50_mb_prompt_is_refused_from_its_content_length_and_the_next_request_is_served_at_once(served):
    server, model = served(max_new_tokens=16)
    prompt = json.dumps(_body("x" * 50 * 2**20)).encode()
    _refused(_post(server, content=prompt), 413, "--max-body-mb", str(len(prompt)))
    reply = _post(server, _body(max_tokens=10**9))  # right after it: capped, not queued behind anything
    assert reply.status_code == 200 and model.calls[-1]["max_new_tokens"] == 16
    _refused(_post(server, _body("x" * 300_000)), 400, "300000 characters", "--max-prompt-chars")
    assert len(model.calls) == 1
    _healthy(server)


def test_the_prompt_tokens_are_counted_before_the_request_is_queued(served):
    server, model = served(Generator(context=100), max_new_tokens=20)
    _refused(_post(server, _body("word " * 90)), 400, "90 text tokens + 20 to generate", "context of 100")
    assert _post(server, _body("word " * 50)).status_code == 200 and len(model.calls) == 1


def test_a_decompression_bomb_png_is_refused_from_its_header(served):
    bomb = _bomb_png()
    assert len(bomb) < 60_000 and image_size(bomb) == ("PNG", 16_000, 16_000)
    server, model = served()
    url = "data:image/png;base64," + base64.b64encode(bomb).decode()
    _refused(_post(server, _body([_image_part(url)])), 400, "16000x16000", "--max-image-pixels")
    assert not model.calls
    _healthy(server)


@pytest.mark.parametrize("url, words", [
    ("file:///etc/passwd", ["base64 data URL"]),
    ("http://127.0.0.1:1/a.png", ["base64 data URL"]),
    ("data:image/png;base64,not*base64!", ["valid base64"]),
    ("data:image/png;base64," + base64.b64encode(b"GIF89a\x01").decode(), ["readable image"]),
    ("data:image/png;base64," + base64.b64encode(b"\x89PNG\r\n\x1a\n" + b"\x00" * 40).decode(), ["readable image"]),
])
def test_image_urls_that_are_not_inline_images(served, url, words):
    server, model = served()
    _refused(_post(server, _body([_image_part(url)])), 400, *words)
    assert not model.calls


def test_n_and_n_times_max_tokens(served):
    server, model = served(max_new_tokens=512)
    _refused(_post(server, _body(n=100_000)), 400, "n")
    _refused(_post(server, _body(n=64, max_tokens=512)), 400, "64 × 512", "16384", "--max-request-tokens")
    assert _post(server, _body(n=32, max_tokens=512)).status_code == 200  # the policy's own requests fit


def test_an_oversized_image_url_list_is_counted_before_any_image_is_decoded(served):
    server, model = served()
    parts = [_image_part(_png_url())] * 1000
    _refused(_post(server, _body(parts)), 400, "1000 images", "limit of 16", "--max-images")
    assert _post(server, _body([_image_part(_png_url())] * 16)).status_code == 200


def test_the_pixels_of_all_images_together_are_limited_before_each_is_decoded(served):
    server, model = served(max_image_pixels=100 * 100, max_request_pixels=15_000)
    _refused(_post(server, _body([_image_part(_png_url(101, 100))])), 400, "101x100", "--max-image-pixels")
    two = [_image_part(_png_url(100, 100)), _image_part(_png_url(100, 100))]
    _refused(_post(server, _body(two)), 400, "5000 pixels left", "--max-request-pixels")
    assert not model.calls
    assert _post(server, _body([_image_part(_png_url(100, 100)), _image_part(_png_url(50, 50))])).status_code == 200


# ---- bodies that lie about their length, and http.server's own refusals --------------------------------------------
def _request(length: int | str, body: bytes, extra: str = "") -> bytes:
    return (f"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            f"Content-Length: {length}\r\n{extra}\r\n").encode() + body


def test_a_content_length_that_promises_more_than_is_sent(served):
    server, _ = served(read_timeout_s=0.5)
    status, body, elapsed = _raw_exchange(server, _request(1000, b'{"model": "x"}'))  # then the client stops writing
    assert status == 400 and "ended after 14 of the 1000 bytes" in body["error"]["message"] and elapsed < FAST_S
    status, body, elapsed = _raw_exchange(server, _request(1000, b'{"model": "x"}'), close_write=False)  # and stalls
    assert status == 408 and "--read-timeout-s" in body["error"]["message"] and elapsed < FAST_S
    _healthy(server)


def test_a_content_length_that_promises_less_than_is_sent(served):
    server, _ = served()
    status, body, _ = _raw_exchange(server, _request(5, json.dumps(_body()).encode()))
    assert status == 400 and "not JSON" in body["error"]["message"]  # the rest is never read as a request
    for length in ("-1", "12abc", "9" * 30):
        status, body, _ = _raw_exchange(server, _request(length, b"{}"))
        assert status in (400, 413) and body["error"]["code"] == status
    _healthy(server)


def test_a_chunked_body_is_limited_while_it_is_read(served):
    server, model = served(max_body_bytes=2**20)
    chunk = b"x" * 2**16
    over = b"".join(b"%x\r\n%s\r\n" % (len(chunk), chunk) for _ in range(20)) + b"0\r\n\r\n"
    head = b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"
    status, body, elapsed = _raw_exchange(server, head + over)
    assert status == 413 and "--max-body-mb" in body["error"]["message"] and elapsed < FAST_S
    data = json.dumps(_body()).encode()
    status, body, _ = _raw_exchange(server, head + b"%x\r\n%s\r\n0\r\n\r\n" % (len(data), data))
    assert status == 200 and body["choices"][0]["message"]["content"] == "ok"


def test_http_level_garbage_gets_openai_shaped_errors(served):
    server, _ = served()
    status, body, _ = _raw_exchange(server, b"GARBAGE\r\n\r\n")
    assert status == 400 and body["error"]["type"] == "invalid_request_error"
    status, body, _ = _raw_exchange(server, b"POST /v1/chat/completions HTTP/1.1\r\n" + b"X-A: b\r\n" * 200 + b"\r\n")
    assert status == 431 and body["error"]["code"] == 431
    status, body, _ = _raw_exchange(server, _request(2, b"{}").replace(b"POST", b"BREW"))
    assert status == 501 and body["error"]["code"] == 501
    status, body, _ = _raw_exchange(server, b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\n\r\n")
    assert status == 411 and "Content-Length" in body["error"]["message"]
    _healthy(server)


# ---- fairness: a bounded queue and a time budget ---------------------------------------------------------------------
def test_a_full_queue_answers_429_with_retry_after_and_the_client_waits_and_retries(served):
    gate = threading.Event()
    server, model = served(Generator(gate), max_batch=1, max_queue=1, batch_wait_s=0.0)
    pending = [threading.Thread(target=httpx.post, args=(server.url + "/chat/completions",),
                                kwargs={"json": _body(f"q{i}"), "timeout": 30}) for i in range(2)]
    pending[0].start()
    while not model.calls:  # the first is generating (held at the gate) ...
        time.sleep(0.01)
    pending[1].start()
    while server.batcher._queue.qsize() < 1:  # ... and the second waits in the queue
        time.sleep(0.01)
    reply = _post(server, _body("third"))
    _refused(reply, 429, "queue is full", "--max-queue 1")
    assert int(reply.headers["Retry-After"]) >= 1
    client = ChatClient(server.url, max_retries=50, max_backoff=0.05)  # honours Retry-After, capped by max_backoff
    threading.Timer(0.3, gate.set).start()
    assert client.complete(_body("fourth"))["choices"][0]["message"]["content"] == "ok"
    assert client.stats.retries >= 1
    for thread in pending:
        thread.join(10)
    _healthy(server)


def test_a_generation_over_the_time_budget_is_cut_with_finish_reason_length(served):
    server, model = served(CuttableGenerator(seconds=30), max_request_s=0.3)
    start = time.perf_counter()
    reply = httpx.post(server.url + "/chat/completions", json=_body(n=2), timeout=30)
    assert time.perf_counter() - start < FAST_S and reply.status_code == 200
    assert [c["finish_reason"] for c in reply.json()["choices"]] == ["length", "length"]
    assert 0 < model.calls[0]["max_time"] <= 0.3


def test_a_model_that_cannot_be_cut_gets_408_at_the_budget_and_a_request_expired_in_the_queue_is_not_run(served):
    gate = threading.Event()
    server, model = served(Generator(gate), max_request_s=0.4, max_batch=1, batch_wait_s=0.0)
    replies = []
    first = threading.Thread(target=lambda: replies.append(httpx.post(
        server.url + "/chat/completions", json=_body("first"), timeout=30)))
    first.start()
    while not model.calls:
        time.sleep(0.01)
    second = _post(server, _body("second"))  # queued behind the held generation until its budget runs out
    _refused(second, 408, "time budget of 0.4 s", "--max-request-s")
    first.join(10)
    _refused(replies[0], 408, "--max-request-s")
    gate.set()
    time.sleep(0.2)
    assert [c["prompts"][0].text for c in model.calls] == ["first"]  # the second never reached the model
    _healthy(server)


def test_the_server_is_still_healthy_and_small_after_every_hostile_request(served):
    server, model = served(read_timeout_s=0.5)
    hostile = [b"not json", b"[" * 100_000 + b"]" * 100_000, json.dumps(_body(n=100_000)).encode(),
               json.dumps(_body([_image_part("data:image/png;base64," + base64.b64encode(_bomb_png()).decode())]))
               .encode(), json.dumps(_body([_image_part(_png_url())] * 500)).encode()]
    for _ in range(3):
        for content in hostile:
            assert 400 <= _post(server, content=content).status_code < 500
    assert not model.calls
    _healthy(server)
