"""The `mock` policy: DeepPHY's random agent, the paper's lower bound. It draws from each env codec's MOCK sampler."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from icprl_core import hookimpl
from icprl_core.models import DecisionRequest

NONSENSE = "I am not sure what to do here."


class MockPolicy:
    """Uniform random answers; `invalid_share` of them unparseable, as DeepPHY's PHYRE mock (10%) answered."""

    uses_images = False

    def __init__(self, invalid_share: float = 0.0) -> None:
        invalid_share = float(invalid_share)
        if not 0.0 <= invalid_share <= 1.0:
            raise ValueError(f"invalid_share must be in [0, 1], got {invalid_share}")
        self.invalid_share = invalid_share

    def propose(self, requests: Sequence[DecisionRequest], n: int) -> list[list[str]]:
        answers = []
        for request in requests:
            rng = np.random.default_rng(request.seed)
            texts = []
            for _ in range(n):
                if self.invalid_share and rng.random() < self.invalid_share:
                    texts.append(NONSENSE)
                else:
                    texts.append(request.codec.mock(rng, request.history))
            answers.append(texts)
        return answers


@hookimpl
def icprl_register_policies(register):
    register("mock", MockPolicy)
