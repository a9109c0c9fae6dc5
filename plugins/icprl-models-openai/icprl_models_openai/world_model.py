"""The `openai` world model: the WM prompt of each query, sent to an OpenAI-compatible chat API at the query's
temperature (the `lcb` strategy asks several), the reply read as strict JSON with `p_succ` and a prediction.

An unusable reply is not an error: it is a failed prediction with the neutral score (see `prediction`), counted in
`failures` and logged, so a long run shows how often the model broke format without stopping. Each prediction carries
its response's usage (`ChatClient.usage`: replayed when read from the cache).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from typing import Any

from icprl_core.models import Prediction, WorldModelQuery
from icprl_core.prompting import wm_prompt

from icprl_models_openai.endpoint import connect
from icprl_models_openai.messages import reply_texts, to_messages
from icprl_models_openai.policy import SEED_RANGE
from icprl_models_openai.prediction import parse_prediction

log = logging.getLogger(__name__)


class OpenAIWorldModel:
    uses_images = True

    def __init__(
        self,
        *,
        top_p: float | None = 1.0,
        max_tokens: int | None = 1024,
        max_images: int = 8,
        json_mode: bool = True,
        send_temperature: bool = True,
        extra_body: dict[str, Any] | None = None,
        **endpoint: Any,
    ) -> None:
        if max_images < 1:
            raise ValueError("max_images must be at least 1")
        self.client, self.model = connect(**endpoint)
        self.top_p, self.max_tokens, self.max_images = top_p, max_tokens, int(max_images)
        self.json_mode, self.send_temperature = bool(json_mode), bool(send_temperature)
        self.extra_body = dict(extra_body or {})
        self.predictions = 0
        self.failures = 0
        self._lock = threading.Lock()

    def predict(self, queries: Sequence[WorldModelQuery]) -> list[Prediction]:
        encoded: dict[int, str] = {}  # one PNG per observation, however many queries share it
        responses = self.client.complete_many([self.body(q, encoded) for q in queries])
        predictions = [parse_prediction((reply_texts(r) or [""])[0]).model_copy(update={"usage": self.client.usage(r)})
                       for r in responses]
        failed = sum(p.failed for p in predictions)
        with self._lock:
            self.predictions += len(predictions)
            self.failures += failed
            total, failures = self.predictions, self.failures
        if failed:
            log.warning("world model %s: %d unusable replies in this batch (%d of %d so far); first: %s",
                        self.model, failed, failures, total, next(p.text for p in predictions if p.failed))
        return predictions

    def body(self, query: WorldModelQuery, encoded: dict[int, str] | None = None) -> dict[str, Any]:
        """One request at the query's temperature (left out with `send_temperature=false`, for models that refuse
        it; their spread under `lcb` then comes from their own sampling), top-p and max_tokens left out when null."""
        body: dict[str, Any] = {
            "model": self.model,
            "messages": to_messages(wm_prompt(query).within(self.max_images), encoded),
            "seed": int(query.seed) % SEED_RANGE,
        }
        if self.send_temperature:
            body["temperature"] = float(query.temperature)
        if self.top_p is not None:
            body["top_p"] = float(self.top_p)
        if self.max_tokens is not None:
            body["max_tokens"] = int(self.max_tokens)
        if self.json_mode:
            body["response_format"] = {"type": "json_object"}
        return body | self.extra_body
