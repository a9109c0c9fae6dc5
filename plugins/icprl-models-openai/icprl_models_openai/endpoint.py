"""Which server, model, key and cache a backend talks to, from its options and the environment.

The base URL and model come from options (`--policy-option base_url=...`, `--model NAME`) or from `OPENAI_BASE_URL`
and `ICPRL_OPENAI_MODEL`. The key is read only from an environment variable (`OPENAI_API_KEY`, or the one named by
`api_key_env`), never from an option, so it stays out of configs, results and shell history. The response cache lives
in `cache` (a folder; `false` turns it off), else `ICPRL_OPENAI_CACHE`, else `~/.cache/icprl/openai`. `price_in` and
`price_out` (USD per million prompt and completion tokens; `price_cached` for cached prompt tokens, else `price_in`)
put a cost estimate on the usage the backend records.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from icprl_models_openai.cache import ResponseCache
from icprl_models_openai.client import ChatClient

BASE_URL_ENV = "OPENAI_BASE_URL"
MODEL_ENV = "ICPRL_OPENAI_MODEL"
CACHE_ENV = "ICPRL_OPENAI_CACHE"
DEFAULT_CACHE = Path("~/.cache/icprl/openai")


def connect(
    *,
    base_url: str | None = None,
    model: str | None = None,
    api_key_env: str = "OPENAI_API_KEY",
    cache: str | bool | None = None,
    timeout: float = 120.0,
    max_retries: int = 6,
    backoff: float = 1.0,
    max_backoff: float = 60.0,
    concurrency: int = 8,
    price_in: float | None = None,
    price_out: float | None = None,
    price_cached: float | None = None,
) -> tuple[ChatClient, str]:
    """A client and the model name to ask for."""
    base_url = base_url or os.environ.get(BASE_URL_ENV)
    model = str(model) if model else os.environ.get(MODEL_ENV)
    if not base_url:
        raise ValueError(f"no server: pass base_url=URL (for example http://127.0.0.1:8000/v1) or set {BASE_URL_ENV}")
    if not model:
        raise ValueError(f"no model: pass model=NAME (--model NAME) or set {MODEL_ENV}")
    client = ChatClient(
        base_url,
        api_key=os.environ.get(api_key_env) or None,
        timeout=float(timeout),
        max_retries=int(max_retries),
        backoff=float(backoff),
        max_backoff=float(max_backoff),
        concurrency=int(concurrency),
        cache=_cache(cache),
        price_in=_price(price_in, "price_in"),
        price_out=_price(price_out, "price_out"),
        price_cached=_price(price_cached, "price_cached"),
    )
    return client, model


def _price(value: Any, name: str) -> float | None:
    """A price in USD per million tokens, or None when not given; a negative or non-numeric one is refused."""
    if value is None:
        return None
    try:
        price = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number of USD per million tokens, got {value!r}") from None
    if not price >= 0:
        raise ValueError(f"{name} must be a non-negative number of USD per million tokens, got {value!r}")
    return price


def _cache(option: str | bool | None) -> ResponseCache | None:
    if option is False or (isinstance(option, str) and option.lower() in ("false", "none", "off", "")):
        return None
    folder: Any = option if isinstance(option, str) else os.environ.get(CACHE_ENV) or DEFAULT_CACHE
    return ResponseCache(folder)
