"""The `hf` policy: a local VLM (Qwen2.5-VL first) prompted with the env's VLA template and the episode history.

One `propose` is one batched `generate` over every request of the lockstep batch, n samples each (n = S for the
PUCT search). Samples are drawn at `temperature` with `top_p` (the paper's 0.7 and 0.95 by default), each request's
from its own seed, so which requests share a `generate` (batch size, workers, resume) does not change them.
Answers carry their token counts (`ChatModel.generate`), with a cost when `price_in`/`price_out` (USD per million
tokens) are given.
"""

from __future__ import annotations

from collections.abc import Sequence

from icprl_core.models import Answer, DecisionRequest
from icprl_core.prompting import vla_prompt
from icprl_models_hf.chat import BadOption, ChatModel

DEFAULT_TEMPERATURE = 0.7
DEFAULT_TOP_P = 0.95


class HFPolicy:
    uses_images = True

    def __init__(
        self,
        model: str,
        device: str = "cpu",
        dtype: str = "float32",
        temperature: float = DEFAULT_TEMPERATURE,
        top_p: float = DEFAULT_TOP_P,
        max_new_tokens: int = 64,
        max_context: int | None = None,
        max_images: int | None = None,
        batch_size: int | None = None,
        price_in: float | None = None,
        price_out: float | None = None,
    ) -> None:
        if not 0.0 < float(top_p) <= 1.0:
            raise BadOption(f"top_p must be in (0, 1], got {top_p}")
        if float(temperature) < 0:
            raise BadOption(f"temperature must be non-negative, got {temperature}")
        self.chat = ChatModel(model, device=device, dtype=dtype, max_context=max_context, max_images=max_images)
        self.temperature = float(temperature)
        self.top_p = float(top_p)
        self.max_new_tokens = int(max_new_tokens)
        self.batch_size = int(batch_size) if batch_size else None
        self.prices = (price_in, price_out)

    def propose(self, requests: Sequence[DecisionRequest], n: int) -> list[list[str]]:
        """n action texts per request; the samples depend only on the requests' own seeds."""
        step = self.batch_size or max(1, len(requests))
        answers: list[list[str]] = []
        for at in range(0, len(requests), step):
            chunk = requests[at:at + step]
            replies = self.chat.generate(
                [vla_prompt(r) for r in chunk],
                n=n,
                temperature=self.temperature,
                top_p=self.top_p,
                max_new_tokens=self.max_new_tokens,
                seeds=[r.seed for r in chunk],
            )
            answers += [[Answer(a, a.usage.priced(*self.prices)) for a in samples] for samples in replies]
        return answers
