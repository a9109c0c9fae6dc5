"""A small OpenAI-compatible chat-completions server for a local VLM, on loopback only.

It lets the `openai` backend (or any OpenAI client) use a model loaded with transformers, for example from another
machine through an SSH tunnel (`ssh -L 8000:127.0.0.1:8000 host`); it never listens on a public address. Requests that
arrive together are generated together: a batcher thread collects up to `max_batch` requests within `batch_wait_s`
and calls the model's `generate` once for those with the same `n`, top-p and token limit (temperatures may differ:
the model samples each row at its own). Images arrive chosen by the client and are never dropped here: a prompt
that does not fit the model's context is refused with 400, as hosted APIs do. Endpoints: `POST
/v1/chat/completions` (no streaming; every completion reports `usage`: prompt, completion and total tokens, as the
model counts them), `GET /v1/models`, `GET /health`. Errors come back in OpenAI's shape,
`{"error": {"message", "type", "code"}}`: 400 for a bad request, 408 for one over its time, 411/413 for a body
without a length or over the limit, 429 (with `Retry-After`) when the queue is full, 500 for a failed generation.

One request must not stall the others (see `limits.py` for the checks and their order): every limit is checked
before the work it protects, cheapest first; the queue is bounded; each request has a time budget, after which its
generation is cut (`finish_reason: "length"`) where the model allows it (a `max_time` argument, or a transformers
model's `generation_config.max_time`) and the request is answered with 408 otherwise. Every path answers: a bug
inside a request is a 500 with its message, and only bugs are logged with a traceback.
"""

from __future__ import annotations

import inspect
import json
import logging
import math
import queue
import re
import sys
import threading
import time
import uuid
from concurrent.futures import CancelledError, Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from icprl_core.models import Usage, total_usage, usage_of
from icprl_core.prompting import Prompt
from icprl_core.validation import TooDeep, first_error, untrusted_json

from icprl_models_openai.limits import LimitExceeded, Limits, check_messages, check_raw_json
from icprl_models_openai.messages import MessageError, from_messages

log = logging.getLogger(__name__)
LOOPBACK = "127.0.0.1"
DRAIN_S = 2.0  # how long a refused body is read and thrown away, so that the client reads the refusal
CUT_GRACE_S = 2.0  # a cut generation ends after the token in progress; the request waits this much longer for it
_LENGTH = re.compile(r"[0-9]{1,15}")
_CHUNK_SIZE = re.compile(rb"[0-9a-fA-F]{1,8}")


class ChatGenerator(Protocol):
    """What the server needs of a model (`icprl_models_hf.chat.ChatModel` is one)."""

    def generate(
        self,
        prompts: list[Prompt],
        n: int,
        temperature: list[float],
        top_p: float,
        max_new_tokens: int,
        seeds: list[int | None] | None = None,
    ) -> list[list[str]]:
        """n replies per prompt, each prompt sampled at its own temperature (0 is greedy) from its own seed; replies
        that are `Answer`s carry the token counts the response reports (a model that counts none reports 0)."""


class ChatRequest(BaseModel):
    """The part of OpenAI's chat-completions request this server reads; other fields are ignored."""

    model_config = ConfigDict(extra="ignore")

    model: str = ""
    messages: list[dict[str, Any]] = Field(min_length=1)
    n: int = Field(default=1, ge=1, le=128)
    temperature: float = Field(default=1.0, ge=0.0, le=2.0)
    top_p: float = Field(default=1.0, gt=0.0, le=1.0)
    max_tokens: int | None = Field(default=None, ge=1)
    max_completion_tokens: int | None = Field(default=None, ge=1)
    seed: int | None = None
    stream: bool = False


@dataclass(frozen=True)
class Sampling:
    """Requests with equal sampling parameters can share one `generate` call."""

    n: int
    top_p: float
    max_new_tokens: int


@dataclass(frozen=True)
class Generated:
    """A request's replies; `cut` when its time budget ended the generation early; the tokens the model counted."""

    texts: list[str]
    cut: bool = False
    usage: Usage | None = None


class QueueFull(Exception):
    """The batcher's queue holds `max_queue` requests; `retry_after` is the server's estimate in seconds."""

    def __init__(self, retry_after: int) -> None:
        super().__init__(f"the server's queue is full; retry after {retry_after} s")
        self.retry_after = retry_after


class TimedOut(Exception):
    """A request's time budget ran out before its generation started."""


@dataclass
class _Job:
    prompt: Prompt
    sampling: Sampling
    temperature: float
    seed: int | None
    deadline: float  # time.monotonic() by which the request must be answered
    future: Future = field(default_factory=Future)


class GenerationBatcher:
    """One thread owns the model; concurrent requests queue here (at most `max_queue` waiting) and are generated in
    batches, each batch limited to the earliest deadline among its requests.

    Each request keeps its own seed inside the batch, so a seeded request is reproduced whatever it is batched with.
    """

    def __init__(self, model: ChatGenerator, max_batch: int = 8, batch_wait_s: float = 0.01,
                 max_queue: int = 64) -> None:
        if max_batch < 1 or max_queue < 1:
            raise ValueError(f"max_batch and max_queue must be at least 1, got {max_batch} and {max_queue}")
        self.model, self.max_batch, self.batch_wait_s = model, max_batch, batch_wait_s
        self.batches: list[int] = []  # the size of each generate call, for logs and tests
        self.can_cut = _time_limit_of(model) is not None
        self._seconds_per_batch = 1.0  # a running estimate, for Retry-After
        self._queue: queue.Queue[_Job | None] = queue.Queue(maxsize=max_queue)
        self._thread = threading.Thread(target=self._loop, name="icprl-serve-generate", daemon=True)
        self._thread.start()

    def submit(self, prompt: Prompt, sampling: Sampling, temperature: float, seed: int | None,
               deadline: float) -> Future:
        """A future of `Generated`; `QueueFull` at once when the queue is full."""
        job = _Job(prompt, sampling, temperature, seed, deadline)
        try:
            self._queue.put_nowait(job)
        except queue.Full:
            raise QueueFull(self.retry_after()) from None
        return job.future

    def retry_after(self) -> int:
        """Whole seconds until the queue has likely moved on by a batch (at least 1)."""
        batches_ahead = self._queue.qsize() / self.max_batch
        return max(1, math.ceil(self._seconds_per_batch * batches_ahead))

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=30)

    def _loop(self) -> None:
        while (first := self._queue.get()) is not None:
            jobs = [first]
            deadline = time.monotonic() + self.batch_wait_s
            stop = False
            while len(jobs) < self.max_batch and (left := deadline - time.monotonic()) > 0:
                try:
                    job = self._queue.get(timeout=left)
                except queue.Empty:
                    break
                if job is None:
                    stop = True
                    break
                jobs.append(job)
            groups: dict[Sampling, list[_Job]] = {}
            for job in self._runnable(jobs):
                groups.setdefault(job.sampling, []).append(job)
            for sampling, group in groups.items():
                self._generate(sampling, group)
            if stop:
                return

    @staticmethod
    def _runnable(jobs: list[_Job]) -> list[_Job]:
        """The jobs still wanted: a request that gave up waiting is skipped; one whose budget ran out in the queue is
        answered 408 without generating (it would only cut its batch short)."""
        now, runnable = time.monotonic(), []
        for job in jobs:
            if not job.future.set_running_or_notify_cancel():
                continue
            if job.deadline <= now:
                job.future.set_exception(TimedOut("its time budget ran out while it waited in the queue"))
            else:
                runnable.append(job)
        return runnable

    def _generate(self, sampling: Sampling, jobs: list[_Job]) -> None:
        self.batches.append(len(jobs))
        started = time.monotonic()
        max_time = max(0.0, min(job.deadline for job in jobs) - started)
        try:
            texts = self._call(sampling, jobs, max_time)
            if len(texts) != len(jobs):
                raise RuntimeError(f"the model returned {len(texts)} answers for {len(jobs)} prompts")
        except Exception as exc:  # a failed generation fails its requests, not the server
            if len(jobs) > 1:  # one bad prompt (too long, say) must not fail the others batched with it
                for job in jobs:
                    self._generate(sampling, [job])
                return
            log.warning("generation failed: %s: %s", type(exc).__name__, exc)
            jobs[0].future.set_exception(exc)
            return
        elapsed = time.monotonic() - started
        self._seconds_per_batch = 0.8 * self._seconds_per_batch + 0.2 * elapsed
        cut = self.can_cut and elapsed >= max_time
        for job, answers in zip(jobs, texts):
            job.future.set_result(Generated(list(answers), cut, total_usage(map(usage_of, answers))))

    def _call(self, sampling: Sampling, jobs: list[_Job], max_time: float) -> list[list[str]]:
        arguments = dict(
            n=sampling.n,
            temperature=[job.temperature for job in jobs],
            top_p=sampling.top_p,
            max_new_tokens=sampling.max_new_tokens,
            seeds=[job.seed for job in jobs],
        )
        prompts = [job.prompt for job in jobs]
        how = _time_limit_of(self.model)
        if how == "argument":
            return self.model.generate(prompts, max_time=max_time, **arguments)  # type: ignore[call-arg]
        if how == "generation_config":
            config = self.model.model.generation_config  # type: ignore[attr-defined]
            before, config.max_time = config.max_time, max_time
            try:
                return self.model.generate(prompts, **arguments)
            finally:
                config.max_time = before
        return self.model.generate(prompts, **arguments)


def _time_limit_of(model: Any) -> str | None:
    """How a generation of `model` can be cut at a deadline: its `generate` takes `max_time`, or it wraps a
    transformers model whose `generation_config.max_time` its `generate` honours (`ChatModel` does), or not at all."""
    try:
        if "max_time" in inspect.signature(model.generate).parameters:
            return "argument"
    except (TypeError, ValueError):
        pass
    config = getattr(getattr(model, "model", None), "generation_config", None)
    return "generation_config" if config is not None and hasattr(config, "max_time") else None


def _text_token_counter(model: Any):
    """A thread-safe count of a text's tokens when the model has a fast (Rust) tokenizer, else None."""
    backend = getattr(getattr(model, "tokenizer", None), "backend_tokenizer", None)
    if backend is None or not hasattr(backend, "encode"):
        return None
    return lambda text: len(backend.encode(text, add_special_tokens=False).ids)


class ChatServer(ThreadingHTTPServer):
    """The HTTP side: one thread per connection, every generation through the batcher."""

    daemon_threads = True
    request_queue_size = 128  # the listen backlog: socketserver's 5 resets connections when many clients start at once

    def __init__(
        self,
        model: ChatGenerator,
        name: str,
        port: int = 8000,
        *,
        max_batch: int = 8,
        batch_wait_s: float = 0.01,
        max_new_tokens: int = 512,
        limits: Limits | None = None,
    ) -> None:
        super().__init__((LOOPBACK, port), _Handler)
        self.name, self.max_new_tokens = name, max_new_tokens
        self.limits = limits or Limits()
        self.max_request_tokens = self.limits.max_request_tokens or 32 * max_new_tokens
        self.max_context = getattr(model, "max_context", None)
        self.count_tokens = _text_token_counter(model) if isinstance(self.max_context, int) else None
        self.batcher = GenerationBatcher(model, max_batch, batch_wait_s, self.limits.max_queue)

    @property
    def url(self) -> str:
        """The base URL clients use (`.../v1`)."""
        return f"http://{LOOPBACK}:{self.server_address[1]}/v1"

    def answer(self, raw: bytes | bytearray, received: float | None = None) -> dict[str, Any]:
        """The chat completion for a request body, or `LimitExceeded` saying what was refused and why."""
        limits = self.limits
        deadline = (received or time.monotonic()) + limits.max_request_s
        check_raw_json(raw, limits)  # its bracket depth bounds the parsed depth: nothing deeper is decoded
        try:
            body = untrusted_json(raw)
        except TooDeep as exc:  # a max_json_depth set past what the decoder is given
            raise LimitExceeded(str(exc)) from None
        except ValueError:
            raise LimitExceeded("the request body is not JSON") from None
        if isinstance(body, dict):
            check_messages(body.get("messages"), limits)
        try:
            request = ChatRequest.model_validate(body)
        except ValidationError as exc:
            raise LimitExceeded(f"invalid request: {first_error(exc)}") from None
        if request.stream:
            raise LimitExceeded("streaming is not supported; send stream=false")
        tokens = min(request.max_completion_tokens or request.max_tokens or self.max_new_tokens, self.max_new_tokens)
        if request.n * tokens > self.max_request_tokens:
            raise LimitExceeded(f"n × max_tokens = {request.n} × {tokens} is over the limit of "
                                f"{self.max_request_tokens} tokens per request (--max-request-tokens)")
        try:
            prompt = from_messages(request.messages, limits.max_image_pixels, limits.max_request_pixels)
        except MessageError as exc:
            raise LimitExceeded(str(exc)) from None
        if self.count_tokens is not None:
            text_tokens = self.count_tokens(prompt.system + "\n" + prompt.text)
            if text_tokens + tokens > self.max_context:
                raise LimitExceeded(f"a prompt of {text_tokens} text tokens + {tokens} to generate exceeds the "
                                    f"context of {self.max_context} tokens")
        generated = self._generated(prompt, Sampling(request.n, request.top_p, tokens), request, deadline)
        reason = "length" if generated.cut else "stop"
        usage = generated.usage or Usage()
        return {
            "id": f"chatcmpl-{uuid.uuid4().hex}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": self.name,
            "choices": [
                {"index": i, "message": {"role": "assistant", "content": text}, "finish_reason": reason}
                for i, text in enumerate(generated.texts)
            ],
            "usage": {"prompt_tokens": usage.tokens_in, "completion_tokens": usage.tokens_out,
                      "total_tokens": usage.tokens_in + usage.tokens_out},
        }

    def _generated(self, prompt: Prompt, sampling: Sampling, request: ChatRequest, deadline: float) -> Generated:
        budget = f"its time budget of {self.limits.max_request_s:g} s (--max-request-s)"
        try:
            future = self.batcher.submit(prompt, sampling, request.temperature, request.seed, deadline)
        except QueueFull as exc:
            raise LimitExceeded(f"{exc} (--max-queue {self.limits.max_queue})", HTTPStatus.TOO_MANY_REQUESTS,
                                headers={"Retry-After": str(exc.retry_after)}) from None
        grace = CUT_GRACE_S if self.batcher.can_cut else 0.0
        try:
            return future.result(timeout=max(0.0, deadline - time.monotonic()) + grace)
        except (FutureTimeout, CancelledError):
            future.cancel()  # skipped if it has not started; a started generation finishes for nobody
            raise LimitExceeded(f"the request ran over {budget}", HTTPStatus.REQUEST_TIMEOUT) from None
        except TimedOut as exc:
            raise LimitExceeded(f"{exc}: {budget}", HTTPStatus.REQUEST_TIMEOUT) from None
        except ValueError as exc:  # the model's refusal of this request (its prompt overflows the context, ...)
            raise LimitExceeded(f"{type(exc).__name__}: {exc}") from None
        except Exception as exc:
            raise LimitExceeded(f"generation failed: {type(exc).__name__}: {exc}",
                                HTTPStatus.INTERNAL_SERVER_ERROR) from None

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A connection that failed outside a request (the client went away, stalled, sent garbage) is one log line;
        a traceback is kept for the server's own bugs."""
        exc = sys.exc_info()[1]
        if isinstance(exc, (ConnectionError, TimeoutError, LimitExceeded)):
            log.info("%s: connection closed: %s: %s", client_address[0], type(exc).__name__, exc)
        else:
            log.exception("%s: connection failed", client_address[0])

    def server_close(self) -> None:
        super().server_close()
        self.batcher.close()


class _Handler(BaseHTTPRequestHandler):
    server: ChatServer
    protocol_version = "HTTP/1.1"  # keep-alive, so a client's connection pool is reused

    def setup(self) -> None:
        self.timeout = self.server.limits.read_timeout_s  # a stalled client cannot hold its thread for ever
        super().setup()

    def do_GET(self) -> None:
        path = self.path.split("?")[0].rstrip("/")
        if path in ("/v1/models", "/models"):
            self._json(HTTPStatus.OK, {"object": "list", "data": [
                {"id": self.server.name, "object": "model", "created": 0, "owned_by": "icprl"}]})
        elif path == "/health":
            self._json(HTTPStatus.OK, {"status": "ok"})
        else:
            self._error(HTTPStatus.NOT_FOUND, f"no such endpoint: GET {path}")

    def do_POST(self) -> None:
        received = time.monotonic()
        path = self.path.split("?")[0].rstrip("/")
        if path not in ("/v1/chat/completions", "/chat/completions"):
            self._error(HTTPStatus.NOT_FOUND, f"no such endpoint: POST {path}")
            self.close_connection = True  # its body, if any, was not read
            return
        try:
            try:
                raw = self._read_body()
            except LimitExceeded:  # the framing cannot be trusted after a bad body: answer, then close
                self.close_connection = True
                raise
            payload = self.server.answer(raw, received)
        except LimitExceeded as exc:
            self._error(exc.status, str(exc), exc.headers)
            if exc.unread_bytes:
                self._discard(exc.unread_bytes)
            return
        except Exception as exc:  # a bug here must still answer, not drop the connection
            log.exception("request failed")
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"{type(exc).__name__}: {exc}")
            return
        self._json(HTTPStatus.OK, payload)

    # ---- the body, read within the limits -----------------------------------------------------------------------
    def _read_body(self) -> bytearray:
        limit = self.server.limits.max_body_bytes
        if "chunked" in self.headers.get("Transfer-Encoding", "").lower():
            return self._read_chunked(limit)
        length = self.headers.get("Content-Length")
        if length is None:
            raise LimitExceeded("a Content-Length header is required", HTTPStatus.LENGTH_REQUIRED)
        if not _LENGTH.fullmatch(length.strip()):
            raise LimitExceeded(f"Content-Length must be a number of bytes, got {length[:40]!r}")
        size = int(length)
        if size > limit:
            raise LimitExceeded(_over_body_limit(size, limit), HTTPStatus.REQUEST_ENTITY_TOO_LARGE, unread_bytes=size)
        return self._read_exactly(size, "its Content-Length announced")

    def _read_exactly(self, size: int, announced: str) -> bytearray:
        body = bytearray(size)
        view, got = memoryview(body), 0
        while got < size:
            try:
                count = self.rfile.readinto1(view[got:])
            except TimeoutError:
                raise LimitExceeded(f"the body stalled after {got} of the {size} bytes {announced}, for "
                                    f"{self.server.limits.read_timeout_s:g} s (--read-timeout-s)",
                                    HTTPStatus.REQUEST_TIMEOUT) from None
            if not count:
                raise LimitExceeded(f"the body ended after {got} of the {size} bytes {announced}")
            got += count
        return body

    def _read_chunked(self, limit: int) -> bytearray:
        body = bytearray()
        while True:
            size_text = self._read_line().split(b";")[0].strip()
            if not _CHUNK_SIZE.fullmatch(size_text):
                raise LimitExceeded(f"a chunked body with a malformed chunk size {size_text[:20]!r}")
            size = int(size_text, 16)
            if size == 0:
                while self._read_line() not in (b"\r\n", b"\n"):  # trailer fields, ignored
                    pass
                return body
            if len(body) + size > limit:  # what is left is unknown: throw away up to the limit again
                raise LimitExceeded(_over_body_limit(len(body) + size, limit), HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                                    unread_bytes=size + limit)
            body += self._read_exactly(size, "its chunk announced")
            self._read_line()

    def _read_line(self) -> bytes:
        try:
            line = self.rfile.readline(65537)
        except TimeoutError:
            raise LimitExceeded("the chunked body stalled", HTTPStatus.REQUEST_TIMEOUT) from None
        if not line.endswith(b"\n"):
            raise LimitExceeded("the chunked body ended early or has a line over 64 KiB")
        return line

    def _discard(self, size: int) -> None:
        """Read and throw away what is left of a refused body for at most DRAIN_S, so that the client, still
        sending, gets to read the refusal instead of a reset connection."""
        ends = time.monotonic() + DRAIN_S
        try:
            self.connection.settimeout(DRAIN_S)
            while size > 0 and time.monotonic() < ends:
                chunk = self.rfile.read1(min(size, 2**20))
                if not chunk:
                    return
                size -= len(chunk)
        except OSError:
            pass

    # ---- answers -------------------------------------------------------------------------------------------------
    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """http.server's own refusals (a malformed request line, headers over its limits, an unknown method) in
        OpenAI's shape too."""
        self.close_connection = True
        if self.request_version == "HTTP/0.9":  # a request line too broken to say; answer with headers anyway
            self.request_version = self.protocol_version
        try:
            status = HTTPStatus(code)
        except ValueError:
            status = HTTPStatus.BAD_REQUEST
        self._error(status, message or status.phrase)

    def _error(self, status: HTTPStatus, message: str, headers: dict[str, str] | None = None) -> None:
        kind = "invalid_request_error" if status < 500 else "server_error"
        self._json(status, {"error": {"message": message, "type": kind, "code": status.value}}, headers)

    def _json(self, status: HTTPStatus, payload: dict[str, Any], headers: dict[str, str] | None = None) -> None:
        data = json.dumps(payload).encode("utf-8")
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        for name, value in (headers or {}).items():
            self.send_header(name, value)
        if self.close_connection:
            self.send_header("Connection", "close")
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, format: str, *args: Any) -> None:
        log.info("%s %s", self.address_string(), format % args)


def _over_body_limit(size: int, limit: int) -> str:
    return f"a request body of {size} bytes is over the limit of {limit} bytes ({limit / 2**20:g} MB, --max-body-mb)"

