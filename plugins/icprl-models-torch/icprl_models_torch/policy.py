"""The `torch` policy: ranks an env's actions with a torch network trained on curated solving and failing actions, as
PHYRE's ranking agents do, and samples its answers from a tempered softmax over that ranking.

Per decision, the candidates are the codec's whole discretized space where it has at most `candidates` actions
(PHYRE's 512, Pooltool's 27, a Kinetix level's, Cut the Rope's), else `candidates` uniform draws of `codec.sample`
(I-PHYRE's click times, Angry Birds' 9,191 shots). Each is scored s = logit p̂ by the network (a checkpoint of the
torch world model's format: `model=all` by default, or a folder); the n answers are n draws from
softmax(s / temperature) (temperature 0: the best, n times), so a PUCT search's prior is the policy's preference.
Where each attempt starts from the same state (PHYRE, I-PHYRE), candidates within the codec's ε of an earlier failed
attempt are dropped first: the policy does not repeat what the history says failed; it also moves away from what
failed, each candidate's score lowered by repel · Σ_f exp(−(d(a, f) / ε)² / 2) over the failed attempts f (an action
near one that failed likely fails too; `repel` 1, chosen on validation shares of PHYRE's and I-PHYRE's train splits,
0 turns it off). The draws use the decision's own
seed, so answers do not depend on the batch. Scores come from the world model's remembered logits where it has seen
the scene (`remember`), so an attempt that restarts from it costs no network pass; the ranker is the process's world
model `torch` of the same checkpoint and options (`world_model.shared`), so a search judging with it asks nothing
the ranking has paid for.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from icprl_core.models import DecisionRequest
from icprl_core.protocols import ActionCodec, EnumerableCodec
from icprl_models_torch import checkpoint
from icprl_models_torch.history import distances, failed_attempts, nearness
from icprl_models_torch.model import row_expected_p
from icprl_models_torch.world_model import REMEMBERED, count, shared

DEFAULT_MODEL = "all"


def digest(model: str | None = None, **_options: object) -> str:
    """What the policy's `model` resolves to (its run's provenance: the checkpoint's weights, configs and routes)."""
    return checkpoint.digest(model or DEFAULT_MODEL)


class TorchPolicy:
    uses_images = True

    def __init__(self, model: str | None = None, candidates: int = 2048, temperature: float = 0.3,
                 repel: float = 1.0, device: str = "cpu", threads: int = 1, remember: int = REMEMBERED) -> None:
        candidates, temperature, repel = count("candidates", candidates, least=1), float(temperature), float(repel)
        if not temperature >= 0:
            raise ValueError(f"temperature must be non-negative, got {temperature}")
        if not repel >= 0:
            raise ValueError(f"repel must be non-negative, got {repel}")
        self.candidates, self.temperature, self.repel = candidates, temperature, repel
        self.ranker = shared(model or DEFAULT_MODEL, device=device, threads=threads, remember=remember)

    def propose(self, requests: Sequence[DecisionRequest], n: int) -> list[list[str]]:
        rngs = [np.random.default_rng(request.seed) for request in requests]
        pools = [self.pool_with_nearness(request, rng) for request, rng in zip(requests, rngs)]
        pairs = [(request, text) for request, (pool, _) in zip(requests, pools) for text in pool]
        scores = self.scores(pairs) if pairs else np.zeros(0)
        answers, at = [], 0
        for (pool, near), rng in zip(pools, rngs):
            own = scores[at : at + len(pool)]
            if self.repel:
                own = own - self.repel * near
            answers.append(draw(pool, own, n, self.temperature, rng))
            at += len(pool)
        return answers

    def pool(self, request: DecisionRequest, rng: np.random.Generator) -> list[str]:
        """The decision's candidate texts, distinct, minus those near an earlier failed attempt from the same start."""
        return self.pool_with_nearness(request, rng)[0]

    def pool_with_nearness(self, request: DecisionRequest, rng: np.random.Generator) -> tuple[list[str], np.ndarray]:
        """`pool`'s texts and each one's `nearness` to the failed attempts, from one distance per pair."""
        codec: ActionCodec = request.codec
        space = codec.actions() if isinstance(codec, EnumerableCodec) else None
        if space is None or len(space) > self.candidates:
            space = [codec.sample(rng) for _ in range(self.candidates)]
        actions = list({codec.format(a): a for a in space}.items())
        distance = distances(codec, [a for _, a in actions], failed_attempts(request))
        kept = ~(distance < codec.epsilon).any(axis=1)
        if not kept.any():
            kept[:] = True  # all tried: the history cannot narrow the choice further
        return [text for (text, _), keep in zip(actions, kept) if keep], nearness(distance[kept], codec.epsilon)

    @torch.no_grad()
    def scores(self, pairs: list[tuple[DecisionRequest, str]]) -> np.ndarray:
        """s = logit p̂ of each (decision, action text) pair."""
        p = row_expected_p(self.ranker.logits(pairs)).clamp(1e-6, 1 - 1e-6)
        return torch.log(p / (1 - p)).cpu().numpy().astype(np.float64)


def draw(pool: list[str], scores: np.ndarray, n: int, temperature: float, rng: np.random.Generator) -> list[str]:
    """n independent draws from softmax(scores / temperature), as a sampling VLM answers n times: the search's prior
    is then the policy's preference; temperature 0: the best, n times."""
    if not pool:
        return []
    if temperature == 0:
        return [pool[int(np.argmax(scores))]] * n
    noise = rng.gumbel(size=(n, len(scores)))  # Gumbel-max: argmax(s / τ + g) is a draw from softmax(s / τ)
    return [pool[i] for i in np.argmax(scores / temperature + noise, axis=1)]
