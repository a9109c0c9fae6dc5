"""The `torch` world model: p_succ for (observation, action text) queries, batched, stochastic under temperature."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from icprl_core.models import Prediction, WorldModelQuery
from icprl_models_torch import checkpoint
from icprl_models_torch.model import encode_images, encode_text, sample_p


DECIMAL = re.compile(r"\d+\.\d+")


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
        config = self.net.config
        # The candidates of one decision share an observation: encode each distinct image once.
        slots: dict[int, int] = {}
        images = []
        for q in queries:
            key = id(q.request.observation)
            if key not in slots:
                slots[key] = len(images)
                images.append(q.request.observation.annotated)
        features = self.net.encode_image(encode_images(images, config.image_size).to(self.device))
        index = torch.tensor([slots[id(q.request.observation)] for q in queries], device=self.device)
        texts = encode_text([query_text(q.request.env, q.action_text, config.action_decimals) for q in queries],
                            config.text_length)
        states = (encode_text([q.request.observation.text for q in queries], config.state_length).to(self.device)
                  if config.state_length else None)
        logits = self.net.score(features[index], texts.to(self.device), states)
        temperatures = torch.tensor([q.temperature for q in queries], dtype=torch.float32, device=self.device)
        uniforms = torch.tensor([np.random.default_rng(q.seed).random() for q in queries], dtype=torch.float32,
                                device=self.device)
        p = sample_p(logits, temperatures, uniforms).clamp(0.0, 1.0).cpu().tolist()
        return [Prediction(p_succ=v, text=f"predicted success probability {v:.2f}") for v in p]
