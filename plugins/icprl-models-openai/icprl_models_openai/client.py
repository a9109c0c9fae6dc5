"""A chat-completions client for many requests at once: a concurrency limit, timeouts, retries with backoff on rate
limits and server errors, and the on-disk response cache.

Batch-first like the policies it serves: `complete_many` sends a whole batch with at most `concurrency` requests in
flight. A request that still fails after its retries raises `APIError`, but only after every other request of the batch
has finished and been cached, so that resuming pays for none of them again.

`usage(response)` reads what a response cost: the `usage` the server reported (prompt, completion, and cached prompt
tokens as `prompt_tokens_details.cached_tokens`), priced when the client was given prices (USD per million tokens);
a response read from the cache is a `Replayed` one, counted as replayed and never as new tokens.
"""

from __future__ import annotations

import email.utils
import ipaddress
import random
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import datetime, timezone
from time import sleep
from typing import Any
from urllib.parse import urlsplit

import httpx

from icprl_core.models import Usage

from icprl_models_openai.cache import ResponseCache, request_key

RETRY_STATUS = frozenset({408, 409, 429})  # plus every 5xx


class APIError(RuntimeError):
    """A request the server refused, or that still failed after every retry; `status` is None for network failures."""

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


@dataclass
class ClientStats:
    """What a client did: requests sent over the network (retries included), retries, and answers read from cache."""

    sent: int = 0
    retries: int = 0
    cache_hits: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def add(self, **counts: int) -> None:
        with self._lock:
            for name, value in counts.items():
                setattr(self, name, getattr(self, name) + value)


class Replayed(dict):
    """A response read from the response cache: an earlier request paid for it, so its tokens are not counted again."""


def response_usage(response: dict[str, Any]) -> Usage:
    """The tokens a response reports (untrusted: anything but a non-negative integer counts as 0); a replayed response
    is one replayed response and no tokens."""
    if isinstance(response, Replayed):
        return Usage(replayed=1)
    usage = response.get("usage")
    if not isinstance(usage, dict):
        return Usage()
    details = usage.get("prompt_tokens_details")
    cached = details.get("cached_tokens") if isinstance(details, dict) else None
    return Usage(tokens_in=_count(usage.get("prompt_tokens")), tokens_out=_count(usage.get("completion_tokens")),
                 cached=_count(cached))


def _count(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) and value >= 0 else 0


def is_loopback(url: str) -> bool:
    host = urlsplit(url).hostname or ""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class ChatClient:
    def __init__(
        self,
        base_url: str,
        *,
        api_key: str | None = None,
        timeout: float = 120.0,
        max_retries: int = 6,
        backoff: float = 1.0,
        max_backoff: float = 60.0,
        concurrency: int = 8,
        cache: ResponseCache | None = None,
        price_in: float | None = None,
        price_out: float | None = None,
        price_cached: float | None = None,
    ) -> None:
        if concurrency < 1:
            raise ValueError(f"concurrency must be at least 1, got {concurrency}")
        if max_retries < 0 or timeout <= 0 or backoff < 0:
            raise ValueError("max_retries must be >= 0, timeout > 0 and backoff >= 0")
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.max_retries, self.backoff, self.max_backoff = max_retries, backoff, max_backoff
        self.concurrency = concurrency
        self.cache = cache
        self.prices = (price_in, price_out, price_cached)
        self.stats = ClientStats()
        self._jitter = random.Random()
        headers = {"Authorization": f"Bearer {api_key}"} if api_key else {}
        self._http = httpx.Client(
            headers=headers,
            timeout=httpx.Timeout(timeout),
            limits=httpx.Limits(max_connections=concurrency, max_keepalive_connections=concurrency),
            trust_env=not is_loopback(base_url),  # a loopback server is never reached through a proxy
        )

    def complete_many(self, bodies: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
        """The responses to `bodies`, in order; at most `concurrency` requests in flight."""
        if len(bodies) <= 1 or self.concurrency == 1:
            outcomes = [self._outcome(body) for body in bodies]
        else:
            with ThreadPoolExecutor(max_workers=min(self.concurrency, len(bodies))) as pool:
                outcomes = list(pool.map(self._outcome, bodies))
        for outcome in outcomes:
            if isinstance(outcome, BaseException):
                raise outcome
        return outcomes  # type: ignore[return-value]

    def complete(self, body: dict[str, Any]) -> dict[str, Any]:
        return self.complete_many([body])[0]

    def usage(self, response: dict[str, Any]) -> Usage:
        """What a response of this client cost (`response_usage`, priced with the client's prices)."""
        return response_usage(response).priced(*self.prices)

    def close(self) -> None:
        self._http.close()

    def _outcome(self, body: dict[str, Any]) -> dict[str, Any] | APIError:
        try:
            return self._cached_or_sent(body)
        except APIError as exc:
            return exc

    def _cached_or_sent(self, body: dict[str, Any]) -> dict[str, Any]:
        key = request_key(self.url, body) if self.cache is not None else ""
        if self.cache is not None and (hit := self.cache.get(key)) is not None:
            self.stats.add(cache_hits=1)
            return Replayed(hit)
        response = self._send(body)
        if self.cache is not None:
            self.cache.put(key, response)
        return response

    def _send(self, body: dict[str, Any]) -> dict[str, Any]:
        for attempt in range(self.max_retries + 1):
            last = attempt == self.max_retries
            self.stats.add(sent=1, retries=int(attempt > 0))
            try:
                reply = self._http.post(self.url, json=body)
            except httpx.TransportError as exc:  # refused, reset, timed out
                if last:
                    raise APIError(f"{self.url}: {type(exc).__name__}: {exc} (after {attempt + 1} tries)") from None
                self._wait(attempt, None)
                continue
            if reply.status_code == 200:
                data = _json_object(reply)
                if data is not None and isinstance(data.get("choices"), list):
                    return data
                problem, status = "a 200 reply that is not a chat completion", 200
            else:
                problem, status = f"HTTP {reply.status_code}: {_error_message(reply)}", reply.status_code
                if status not in RETRY_STATUS and status < 500:
                    raise APIError(f"{self.url}: {problem}", status)
            if last:
                raise APIError(f"{self.url}: {problem} (after {attempt + 1} tries)", status)
            self._wait(attempt, reply.headers.get("retry-after"))
        raise AssertionError("unreachable")

    def _wait(self, attempt: int, retry_after: str | None) -> None:
        """Sleep before retry `attempt + 1`: the server's Retry-After when it gives one, else exponential backoff
        with jitter (so that many clients rate-limited together do not come back together); never over max_backoff."""
        delay = _retry_after_seconds(retry_after)
        if delay is None:
            delay = self.backoff * 2**attempt * self._jitter.uniform(0.5, 1.0)
        sleep(min(max(delay, 0.0), self.max_backoff))


def _json_object(reply: httpx.Response) -> dict[str, Any] | None:
    try:
        data = reply.json()
    except ValueError:
        return None
    return data if isinstance(data, dict) else None


def _error_message(reply: httpx.Response) -> str:
    data = _json_object(reply)
    error = data.get("error") if data else None
    if isinstance(error, dict) and error.get("message"):
        return str(error["message"])[:500]
    if isinstance(error, str):
        return error[:500]
    return reply.text[:200] or reply.reason_phrase


def _retry_after_seconds(value: str | None) -> float | None:
    if not value:
        return None
    try:
        return float(value)
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=timezone.utc)
    return (when - datetime.now(timezone.utc)).total_seconds()
