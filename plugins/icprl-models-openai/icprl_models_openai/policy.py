"""The `openai` policy: a VLA prompt per decision request, sent to an OpenAI-compatible chat API, n samples each.

All requests of a batch are in flight together (up to the client's concurrency). The n samples of a request are asked
as `n` choices of one completion, `max_choices` at a time (set `max_choices=1` for servers that ignore `n`); each chunk
carries its own seed, derived from the request's, so a rerun sends the same requests and the cache answers them.
Each answer is an `Answer` carrying usage: a response's whole usage rides on its first choice (OpenAI reports usage
per response, not per choice), so a request's samples sum to what its responses cost.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from icprl_core.models import Answer, DecisionRequest
from icprl_core.prompting import vla_prompt

from icprl_models_openai.client import APIError
from icprl_models_openai.endpoint import connect
from icprl_models_openai.messages import reply_texts, to_messages

SEED_RANGE = 2**31  # what every OpenAI-compatible server accepts as `seed`


class OpenAIPolicy:
    uses_images = True

    def __init__(
        self,
        *,
        temperature: float | None = 0.7,
        top_p: float | None = 0.95,
        max_tokens: int | None = 1024,
        max_images: int = 8,
        max_choices: int = 32,
        extra_body: dict[str, Any] | None = None,
        **endpoint: Any,
    ) -> None:
        if max_choices < 1 or max_images < 1:
            raise ValueError("max_choices and max_images must be at least 1")
        self.client, self.model = connect(**endpoint)
        self.temperature, self.top_p, self.max_tokens = temperature, top_p, max_tokens
        self.max_images, self.max_choices = int(max_images), int(max_choices)
        self.extra_body = dict(extra_body or {})

    def propose(self, requests: Sequence[DecisionRequest], n: int) -> list[list[str]]:
        bodies, owners = [], []
        encoded: dict[int, str] = {}
        for r, request in enumerate(requests):
            messages = to_messages(vla_prompt(request).within(self.max_images), encoded)
            for chunk, start in enumerate(range(0, n, self.max_choices)):
                size = min(self.max_choices, n - start)
                bodies.append(self.body(messages, size, (request.seed + chunk) % SEED_RANGE))
                owners.append((r, size))
        answers: list[list[str]] = [[] for _ in requests]
        for (r, size), response in zip(owners, self.client.complete_many(bodies)):
            texts = reply_texts(response)
            if len(texts) < size:
                raise APIError(
                    f"asked for {size} choices and got {len(texts)}; for a server that ignores `n`, "
                    "pass --policy-option max_choices=1"
                )
            usage = self.client.usage(response)
            answers[r].extend(Answer(text, usage if j == 0 else None) for j, text in enumerate(texts[:size]))
        return answers

    def body(self, messages: list[dict[str, Any]], n: int, seed: int) -> dict[str, Any]:
        """One request; a sampling option set to null is left out (reasoning models refuse temperature and top_p)."""
        body: dict[str, Any] = {"model": self.model, "messages": messages, "n": n, "seed": seed}
        for name, value in (("temperature", self.temperature), ("top_p", self.top_p), ("max_tokens", self.max_tokens)):
            if value is not None:
                body[name] = int(value) if name == "max_tokens" else float(value)
        return body | self.extra_body
