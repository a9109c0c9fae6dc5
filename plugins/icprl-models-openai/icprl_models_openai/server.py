"""A small OpenAI-compatible chat-completions server for a local VLM, on loopback only.

It lets the `openai` backend (or any OpenAI client) use a model loaded with transformers, for example from another
machine through an SSH tunnel (`ssh -L 8000:127.0.0.1:8000 host`); it never listens on a public address. Requests that
arrive together are generated together: a batcher thread collects up to `max_batch` requests within `batch_wait_s`
and calls the model's `generate` once for those with the same `n`, top-p and token limit (temperatures may differ:
the model samples each row at its own). Images arrive chosen by the client and are never dropped here: a prompt
that does not fit the model's context is refused with 400, as hosted APIs do. Endpoints: `POST
/v1/chat/completions` (no streaming), `GET /v1/models`, `GET /health`. Errors come back in OpenAI's shape,
`{"error": {"message", "type", "code"}}`, with 400 for a bad request and 500 for a failed generation.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
import uuid
from concurrent.futures import Future
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from icprl_core.prompting import Prompt

from icprl_models_openai.messages import MessageError, from_messages

log = logging.getLogger(__name__)
LOOPBACK = "127.0.0.1"
MAX_BODY_BYTES = 64 * 2**20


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
        """n replies per prompt, each prompt sampled at its own temperature (0 is greedy) from its own seed."""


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


@dataclass
class _Job:
    prompt: Prompt
    sampling: Sampling
    temperature: float
    seed: int | None
    future: Future


class GenerationBatcher:
    """One thread owns the model; concurrent requests queue here and are generated in batches.

    Each request keeps its own seed inside the batch, so a seeded request is reproduced whatever it is batched with.
    """

    def __init__(self, model: ChatGenerator, max_batch: int = 8, batch_wait_s: float = 0.01) -> None:
        if max_batch < 1:
            raise ValueError(f"max_batch must be at least 1, got {max_batch}")
        self.model, self.max_batch, self.batch_wait_s = model, max_batch, batch_wait_s
        self.batches: list[int] = []  # the size of each generate call, for logs and tests
        self._queue: queue.Queue[_Job | None] = queue.Queue()
        self._thread = threading.Thread(target=self._loop, name="icprl-serve-generate", daemon=True)
        self._thread.start()

    def submit(self, prompt: Prompt, sampling: Sampling, temperature: float, seed: int | None) -> list[str]:
        future: Future = Future()
        self._queue.put(_Job(prompt, sampling, temperature, seed, future))
        return future.result()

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
            for job in jobs:
                groups.setdefault(job.sampling, []).append(job)
            for sampling, group in groups.items():
                self._generate(sampling, group)
            if stop:
                return

    def _generate(self, sampling: Sampling, jobs: list[_Job]) -> None:
        self.batches.append(len(jobs))
        try:
            texts = self.model.generate(
                [job.prompt for job in jobs],
                n=sampling.n,
                temperature=[job.temperature for job in jobs],
                top_p=sampling.top_p,
                max_new_tokens=sampling.max_new_tokens,
                seeds=[job.seed for job in jobs],
            )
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
        for job, answers in zip(jobs, texts):
            job.future.set_result(list(answers))


class ChatServer(ThreadingHTTPServer):
    """The HTTP side: one thread per connection, every generation through the batcher."""

    daemon_threads = True

    def __init__(
        self,
        model: ChatGenerator,
        name: str,
        port: int = 8000,
        *,
        max_batch: int = 8,
        batch_wait_s: float = 0.01,
        max_new_tokens: int = 512,
    ) -> None:
        super().__init__((LOOPBACK, port), _Handler)
        self.name, self.max_new_tokens = name, max_new_tokens
        self.batcher = GenerationBatcher(model, max_batch, batch_wait_s)

    @property
    def url(self) -> str:
        """The base URL clients use (`.../v1`)."""
        return f"http://{LOOPBACK}:{self.server_address[1]}/v1"

    def answer(self, body: Any) -> dict[str, Any]:
        """The chat completion for a request body, or `_RequestError`."""
        try:
            request = ChatRequest.model_validate(body)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"]) or "body"
            raise _RequestError(f"invalid request: {where}: {first['msg']}") from None
        if request.stream:
            raise _RequestError("streaming is not supported; send stream=false")
        try:
            prompt = from_messages(request.messages)
        except MessageError as exc:
            raise _RequestError(str(exc)) from None
        limit = request.max_completion_tokens or request.max_tokens or self.max_new_tokens
        sampling = Sampling(request.n, request.top_p, min(limit, self.max_new_tokens))
        try:
            texts = self.batcher.submit(prompt, sampling, request.temperature, request.seed)
        except ValueError as exc:  # the model's refusal of this request (its prompt overflows the context, ...)
            raise _RequestError(f"{type(exc).__name__}: {exc}") from None
        except Exception as exc:
            raise _RequestError(f"generation failed: {type(exc).__name__}: {exc}", HTTPStatus.INTERNAL_SERVER_ERROR)
        return {
            "id": f"chatcmpl-{uuid.uuid4().hex}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": self.name,
            "choices": [
                {"index": i, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}
                for i, text in enumerate(texts)
            ],
        }

    def server_close(self) -> None:
        super().server_close()
        self.batcher.close()


class _RequestError(Exception):
    def __init__(self, message: str, status: HTTPStatus = HTTPStatus.BAD_REQUEST) -> None:
        super().__init__(message)
        self.status = status


class _Handler(BaseHTTPRequestHandler):
    server: ChatServer
    protocol_version = "HTTP/1.1"  # keep-alive, so a client's connection pool is reused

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
        path = self.path.split("?")[0].rstrip("/")
        if path not in ("/v1/chat/completions", "/chat/completions"):
            self._error(HTTPStatus.NOT_FOUND, f"no such endpoint: POST {path}")
            return
        length = self.headers.get("Content-Length")
        if length is None or not length.isdigit():
            self._error(HTTPStatus.LENGTH_REQUIRED, "a Content-Length header is required")
            return
        if int(length) > MAX_BODY_BYTES:
            self._error(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"request body over {MAX_BODY_BYTES} bytes")
            self.close_connection = True
            return
        raw = self.rfile.read(int(length))
        try:
            body = json.loads(raw)
        except ValueError:
            self._error(HTTPStatus.BAD_REQUEST, "the request body is not JSON")
            return
        try:
            payload = self.server.answer(body)
        except _RequestError as exc:
            self._error(exc.status, str(exc))
            return
        except Exception as exc:  # a bug here must still answer, not drop the connection
            log.exception("request failed")
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"{type(exc).__name__}: {exc}")
            return
        self._json(HTTPStatus.OK, payload)

    def _error(self, status: HTTPStatus, message: str) -> None:
        kind = "invalid_request_error" if status < 500 else "server_error"
        self._json(status, {"error": {"message": message, "type": kind, "code": status.value}})

    def _json(self, status: HTTPStatus, payload: dict[str, Any]) -> None:
        data = json.dumps(payload).encode("utf-8")
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, format: str, *args: Any) -> None:
        log.info("%s %s", self.address_string(), format % args)
