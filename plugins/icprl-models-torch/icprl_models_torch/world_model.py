"""The `torch` world model: p_succ for (observation, action text) queries, batched, stochastic under temperature."""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np
import torch

from icprl_core.models import DecisionRequest, Prediction, WorldModelQuery
from icprl_models_torch import checkpoint
from icprl_models_torch.model import WorldModelNet, encode_images, encode_text, sample_p


DECIMAL = re.compile(r"\d+\.\d+")
CHUNK = 256  # pairs per pass: on the 2-core machine 4,096 pairs took 1.2 s in chunks of 256, 3.9 s in one pass


def query_text(env: str, action_text: str, decimals: dict[str, int] | None = None) -> str:
    """What the network reads of an action: the env's name and the action's canonical text, its decimal numbers
    rounded where `decimals` names the env (ModelConfig.action_decimals: I-PHYRE's recorded solutions time their
    events on a grid of x.x5 s and curation's failures on one of x.x0 s, a format the network must not learn as the
    label)."""
    places = (decimals or {}).get(env)
    if places is not None:
        action_text = DECIMAL.sub(lambda m: f"{float(m.group()):.{places}f}", action_text)
    return f"{env}: {action_text}"


class TorchWorldModel:
    """Loads a checkpoint (`model=NAME` of a shipped one, `all` say, or `model=PATH`; default: `phyre-iphyre`)."""

    uses_images = True

    def __init__(self, model: str | None = None, device: str = "cpu", threads: int | None = None) -> None:
        if threads:
            torch.set_num_threads(int(threads))
        self.path = checkpoint.resolve(model or None)
        self.net, self.meta = checkpoint.load(self.path)
        self.device = torch.device(device)
        self.net.to(self.device)

    @torch.no_grad()
    def predict(self, queries: Sequence[WorldModelQuery]) -> list[Prediction]:
        if not queries:
            return []
        logits = bin_logits(self.net, [(q.request, q.action_text) for q in queries], self.device)
        temperatures = torch.tensor([q.temperature for q in queries], dtype=torch.float32, device=self.device)
        uniforms = torch.tensor([np.random.default_rng(q.seed).random() for q in queries], dtype=torch.float32,
                                device=self.device)
        p = sample_p(logits, temperatures, uniforms).clamp(0.0, 1.0).cpu().tolist()
        return [Prediction(p_succ=v, text=f"predicted success probability {v:.2f}") for v in p]


@torch.no_grad()
def bin_logits(net: WorldModelNet, pairs: Sequence[tuple[DecisionRequest, str]], device: torch.device) -> torch.Tensor:
    """The network's p_succ bin logits (N, 11) for (decision, action text) pairs: what the world model samples from
    and the policy ranks by. The pairs of one decision share an observation, whose image and text state are encoded
    once; the pairs go through the network in chunks of CHUNK (a batch's per-pair feature maps stay small)."""
    config = net.config
    slots: dict[int, int] = {}
    observations = []
    for request, _ in pairs:
        key = id(request.observation)
        if key not in slots:
            slots[key] = len(observations)
            observations.append(request.observation)
    features = net.encode_image(encode_images([o.annotated for o in observations], config.image_size).to(device))
    states = (net.read_state(encode_text([o.text for o in observations], config.state_length).to(device))
              if config.state_length else None)
    index = torch.tensor([slots[id(request.observation)] for request, _ in pairs], device=device)
    texts = encode_text([query_text(request.env, text, config.action_decimals) for request, text in pairs],
                        config.text_length).to(device)
    return torch.cat([
        net.score(features[index[i : i + CHUNK]], texts[i : i + CHUNK],
                  states[index[i : i + CHUNK]] if states is not None else None)
        for i in range(0, len(pairs), CHUNK)
    ])
