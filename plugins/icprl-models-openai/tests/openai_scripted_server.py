"""A chat API on 127.0.0.1 that misbehaves on purpose, for the client's tests.

`ScriptedServer` plays a script of failures (status codes, Retry-After, delays, broken bodies) request by request, then
answers through a reply function (by default a canned completion; the end-to-end tests forward to the real loopback
server). It records every body it receives and the most requests it had in flight at once. A completion that has no
`usage` gets one made up from the request (`made_up_usage`), as OpenAI reports it; `reported` keeps every usage it
sent, for tests that check what a run counted.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Step:
    """One scripted answer: an HTTP status with a body (JSON or raw text), headers, and a delay before answering."""

    status: int = 200
    body: Any = None
    headers: dict[str, str] = field(default_factory=dict)
    delay: float = 0.0


def completion(texts: list[str]) -> dict[str, Any]:
    return {
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "choices": [{"index": i, "message": {"role": "assistant", "content": t}, "finish_reason": "stop"}
                    for i, t in enumerate(texts)],
    }


def made_up_usage(body: dict[str, Any], completion: dict[str, Any]) -> dict[str, Any]:
    """Token counts that differ from request to request: about a token per 4 characters, a third of the prompt
    cached."""
    prompt = len(json.dumps(body.get("messages"))) // 4 + 1
    out = sum(len(str(c.get("message", {}).get("content"))) // 4 + 1 for c in completion["choices"])
    return {"prompt_tokens": prompt, "completion_tokens": out, "total_tokens": prompt + out,
            "prompt_tokens_details": {"cached_tokens": prompt // 3}}


def numbered_reply(body: dict[str, Any]) -> Step:
    """n choices that name the request's seed, so tests can tell answers apart."""
    return Step(body=completion([f"seed {body.get('seed')} choice {i}" for i in range(body.get("n", 1))]))


class ScriptedServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, script: list[Step] | None = None, reply: Callable[[dict], Step] = numbered_reply,
                 delay: float = 0.0, port: int = 0) -> None:
        super().__init__(("127.0.0.1", port), _ScriptedHandler)
        self.script, self.reply, self.delay = list(script or []), reply, delay
        self.bodies: list[dict[str, Any]] = []
        self.reported: list[dict[str, Any]] = []
        self.headers_seen: list[dict[str, str]] = []
        self.in_flight = self.max_in_flight = 0
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/v1"

    def next_step(self, body: dict[str, Any]) -> Step:
        with self.lock:
            self.bodies.append(body)
            scripted = self.script.pop(0) if self.script else None
        return scripted or self.reply(body)

    stopped = False

    def stop(self) -> None:
        self.stopped = True
        self.shutdown()
        self.server_close()


class _ScriptedHandler(BaseHTTPRequestHandler):
    server: ScriptedServer
    protocol_version = "HTTP/1.1"

    def do_POST(self) -> None:
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        server = self.server
        with server.lock:
            server.headers_seen.append(dict(self.headers))
            server.in_flight += 1
            server.max_in_flight = max(server.max_in_flight, server.in_flight)
        try:
            step = server.next_step(body)
            time.sleep(step.delay or server.delay)
            if step.status == 200 and isinstance(step.body, dict) and "choices" in step.body:
                reply = dict(step.body)
                reply.setdefault("usage", made_up_usage(body, reply))
                with server.lock:
                    server.reported.append(reply["usage"])
                step = Step(step.status, reply, step.headers)
            raw = step.body if isinstance(step.body, (str, bytes)) else json.dumps(step.body or {})
            data = raw.encode() if isinstance(raw, str) else raw
            self.send_response(step.status)
            for name, value in step.headers.items():
                self.send_header(name, value)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)
        except (BrokenPipeError, ConnectionResetError):  # the client timed out and left
            pass
        finally:
            with server.lock:
                server.in_flight -= 1

    def log_message(self, format: str, *args: Any) -> None:
        pass
