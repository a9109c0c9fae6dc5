"""The network: a CoordConv image encoder, a byte-level action-text encoder, action-to-image attention, and a head
over p_succ bins. With `state_length > 0` it also reads the observation's short text state (the env's own
sentences: which pins hold the candy, the bird on the slingshot, the balls' positions) through a second byte encoder
whose features join the action's; 0 (the default, and the paper-setup checkpoint) reads the image and action only.
`action_decimals` rounds the numbers of an env's action text before the network reads them (world_model.query_text).
`members > 1` makes the checkpoint an ensemble (`Ensemble`): that many networks trained alike from consecutive seeds.

The head mirrors how the paper's VLM world model reports p_succ: as a value it writes ("0.7"), sampled from a
distribution over such values. Here that distribution is explicit: logits over the bins 0.0, 0.1, ..., 1.0.
  - the trained quantity (BCE against the label) is the expectation p̂ = Σ_b softmax(logits)_b · b;
  - at temperature 0 the model reports p̂; at temperature τ > 0 it samples a bin from softmax(logits / τ),
    so the `lcb` strategy sees a real spread that grows with τ and with the model's own uncertainty.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from pydantic import BaseModel, Field
from torch import nn
from torch.nn import functional as F

BINS = torch.linspace(0.0, 1.0, 11)


class ModelConfig(BaseModel):
    image_size: int = 64
    text_length: int = 96
    channels: int = 48
    text_dim: int = 96
    hidden: int = 192
    dropout: float = 0.1
    state_length: int = 0
    action_decimals: dict[str, int] = Field(default_factory=dict)
    members: int = Field(default=1, ge=1)


def encode_text(texts: list[str], length: int) -> torch.Tensor:
    """Bytes of each text (UTF-8, truncated, zero-padded); byte b is token b + 1 so that 0 means padding."""
    out = torch.zeros((len(texts), length), dtype=torch.long)
    for i, text in enumerate(texts):
        data = text.encode("utf-8", "replace")[:length]
        out[i, : len(data)] = torch.tensor(list(data), dtype=torch.long) + 1
    return out


def encode_images(images: list[np.ndarray], size: int) -> torch.Tensor:
    """RGB uint8 arrays → float tensor (N, 3, size, size) of "ink", 1 − value/255: the scenes are drawn on light
    backgrounds, so objects become sparse positive signals that ReLU features pick up (white would be all ones)."""
    from PIL import Image

    batch = np.stack(
        [np.asarray(Image.fromarray(np.asarray(im, dtype=np.uint8)).convert("RGB").resize((size, size), Image.BILINEAR))
         for im in images]
    )
    return 1.0 - torch.from_numpy(batch).permute(0, 3, 1, 2).float() / 255.0


def _coords(x: torch.Tensor) -> torch.Tensor:
    n, _, h, w = x.shape
    ys = torch.linspace(-1, 1, h, device=x.device).view(1, 1, h, 1).expand(n, 1, h, w)
    xs = torch.linspace(-1, 1, w, device=x.device).view(1, 1, 1, w).expand(n, 1, h, w)
    return torch.cat([x, xs, ys], dim=1)


class WorldModelNet(nn.Module):
    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        c = config.channels
        self.convs = nn.ModuleList(
            [
                nn.Conv2d(3 + 2, c, 5, stride=2, padding=2),
                nn.Conv2d(c + 2, c, 3, stride=2, padding=1),
                nn.Conv2d(c + 2, c, 3, stride=1, padding=1),
            ]
        )
        self.byte_embedding = nn.Embedding(257, 32, padding_idx=0)
        self.position_embedding = nn.Parameter(torch.zeros(config.text_length, 32))
        self.text_conv = nn.Conv1d(32, config.text_dim, 5, padding=2)
        if config.state_length:
            self.state_position = nn.Parameter(torch.zeros(config.state_length, 32))
            self.state_conv = nn.Conv1d(32, config.text_dim, 5, padding=2)
            self.state_mix = nn.Linear(2 * config.text_dim, config.text_dim)
        self.query = nn.Linear(config.text_dim, c + 2)
        self.film = nn.Linear(config.text_dim, 2 * (c + 2))
        self.mix = nn.Conv2d(c + 2, c, 1)
        self.head = nn.Sequential(
            nn.Linear(config.text_dim + 2 * (c + 2) + c, config.hidden), nn.ReLU(), nn.Dropout(config.dropout),
            nn.Linear(config.hidden, config.hidden), nn.ReLU(), nn.Dropout(config.dropout),
            nn.Linear(config.hidden, len(BINS)),
        )

    def encode_image(self, images: torch.Tensor) -> torch.Tensor:
        """CoordConv feature map (N, C+2, H, W): coordinates are appended before every convolution."""
        x = images
        for conv in self.convs:
            x = conv(_coords(x)).relu()
        return _coords(x)

    def _read(self, texts: torch.Tensor, position: torch.Tensor, conv: nn.Conv1d) -> torch.Tensor:
        tokens = self.byte_embedding(texts) + position[: texts.shape[1]]
        mask = (texts > 0).unsqueeze(1)
        return conv(tokens.transpose(1, 2)).relu().masked_fill(~mask, 0.0).amax(dim=2)

    def read_state(self, states: torch.Tensor) -> torch.Tensor:
        """Features (N, text_dim) of state-text tokens: one per observation, shared by the actions asked about it."""
        return self._read(states, self.state_position, self.state_conv)

    def score(self, features: torch.Tensor, texts: torch.Tensor, state: torch.Tensor | None = None) -> torch.Tensor:
        """Bin logits (N, 11) for image features, action-text tokens and (with `state_length`) state features
        (`read_state`). The text reaches the image twice: it modulates every location (FiLM, then a max over
        locations: "is there something where the action acts?") and it attends over locations."""
        text = self._read(texts, self.position_embedding, self.text_conv)
        if self.config.state_length:
            if state is None:
                raise ValueError("this world model reads the observation's text state: pass its features")
            text = self.state_mix(torch.cat([text, state], dim=1)).relu()
        flat = features.flatten(2)  # (N, C+2, HW)
        attention = torch.einsum("nc,nch->nh", self.query(text), flat) / flat.shape[1] ** 0.5
        attended = torch.einsum("nh,nch->nc", attention.softmax(dim=1), flat)
        gamma, beta = self.film(text).chunk(2, dim=1)
        modulated = (features * (1 + gamma[:, :, None, None]) + beta[:, :, None, None]).relu()
        present = self.mix(modulated).relu().flatten(2).amax(dim=2)
        return self.head(torch.cat([text, attended, flat.mean(dim=2), present], dim=1))

    def forward(self, images: torch.Tensor, texts: torch.Tensor, states: torch.Tensor | None = None) -> torch.Tensor:
        state = self.read_state(states) if self.config.state_length and states is not None else None
        return self.score(self.encode_image(images), texts, state)


class Ensemble(nn.Module):
    """`config.members` networks of one config, trained alike from seeds s, s + 1, ... (train.py): the p_succ bins
    are the members' mean distribution, a mixture. A single seed's ranking moves the torch agent's figures by as much
    as the margins it is judged on (benchmarks/torch_seed_spread.py); the mixture's rests on no single seed, and a bin
    sampled from it (temperature > 0) also spreads where the members disagree, which the lcb strategy reads as
    uncertainty."""

    def __init__(self, config: ModelConfig, nets: list[WorldModelNet] | None = None) -> None:
        super().__init__()
        self.config = config
        self.members = nn.ModuleList(nets or [WorldModelNet(config) for _ in range(config.members)])
        if len(self.members) != config.members:
            raise ValueError(f"an ensemble of {config.members} members was given {len(self.members)} networks")

    def forward(self, images: torch.Tensor, texts: torch.Tensor, states: torch.Tensor | None = None) -> torch.Tensor:
        return mixture([member(images, texts, states) for member in self.members])


class Routed(nn.Module):
    """Networks that each serve some envs (checkpoint.py's routed checkpoints): `routes` names an env's network, every
    other env is served by `default`. Why: a recipe change can help one env and hurt others (sampled PHYRE curation,
    the package README); routing gives that env its better network without the losses elsewhere. The networks read
    the same inputs (their configs agree but for `members`), so one encoding of a dataset serves them all."""

    def __init__(self, nets: dict[str, WorldModelNet | Ensemble], routes: dict[str, str], default: str) -> None:
        super().__init__()
        unknown = sorted({*routes.values(), default} - set(nets))
        if unknown:
            raise ValueError(f"routes name networks it does not have: {', '.join(unknown)} "
                             f"(it has {', '.join(sorted(nets))})")
        inputs = {name: net.config.model_copy(update={"members": 1}) for name, net in nets.items()}
        differ = sorted(name for name, config in inputs.items() if config != inputs[default])
        if differ:
            raise ValueError(f"routed networks must read the same inputs: {', '.join(differ)} and {default} have "
                             "different configs")
        self.nets = nn.ModuleDict(nets)
        self.routes, self.default = dict(routes), default
        self.config = nets[default].config

    def serving(self, env: str) -> str:
        """The name of the network that answers for `env`."""
        return self.routes.get(env, self.default)


def serving(net: WorldModelNet | Ensemble | Routed, env: str) -> WorldModelNet | Ensemble:
    """The network that answers for `env`: a routed checkpoint's network for it, any other network itself."""
    return net.nets[net.serving(env)] if isinstance(net, Routed) else net


def by_network(net: WorldModelNet | Ensemble | Routed,
               envs: list[str]) -> list[tuple[WorldModelNet | Ensemble, list[int]]]:
    """Rows grouped by the network that answers for their env (`serving`): one group where nothing is routed."""
    groups: dict[int, tuple[WorldModelNet | Ensemble, list[int]]] = {}
    for i, env in enumerate(envs):
        network = serving(net, env)
        groups.setdefault(id(network), (network, []))[1].append(i)
    return list(groups.values())


def build(config: ModelConfig) -> WorldModelNet | Ensemble:
    """The network a config describes: one WorldModelNet, or an Ensemble of `members` of them."""
    return Ensemble(config) if config.members > 1 else WorldModelNet(config)


def members(net: WorldModelNet | Ensemble) -> list[WorldModelNet]:
    return list(net.members) if isinstance(net, Ensemble) else [net]


def mixture(logits: list[torch.Tensor]) -> torch.Tensor:
    """Bin logits of the members' mean distribution (log of the mean softmax); one member's logits unchanged."""
    if len(logits) == 1:
        return logits[0]
    return torch.logsumexp(torch.stack([row.log_softmax(dim=-1) for row in logits]), dim=0) - math.log(len(logits))


def expected_p(logits: torch.Tensor) -> torch.Tensor:
    """p̂ = Σ_b softmax(logits)_b · b, the differentiable success probability the trainer fits. A matrix-vector
    product: a row's low bits depend on how many rows come with it, so what a model answers reads `row_expected_p`."""
    return logits.softmax(dim=-1) @ BINS.to(logits.device)


def row_expected_p(logits: torch.Tensor) -> torch.Tensor:
    """expected_p row by row (multiply, then sum each row), whose bits do not depend on the other rows: a query's p̂
    is the same in any batch. The trainer keeps expected_p, the form the shipped checkpoints were trained with (a
    rebuild gives their bytes)."""
    return (logits.softmax(dim=-1) * BINS.to(logits.device)).sum(dim=-1)


def sample_p(logits: torch.Tensor, temperatures: torch.Tensor, uniforms: torch.Tensor) -> torch.Tensor:
    """p at each query's temperature: the expectation at τ = 0; above it, the bin that the query's own uniform draw
    picks from softmax(logits / τ) (inverse CDF, so a query's answer does not depend on its batch)."""
    out = row_expected_p(logits)
    hot = temperatures > 0
    if hot.any():
        probs = (logits[hot] / temperatures[hot].unsqueeze(1)).softmax(dim=-1)
        picks = torch.searchsorted(probs.cumsum(dim=1), uniforms[hot].unsqueeze(1)).squeeze(1).clamp(max=len(BINS) - 1)
        out[hot] = BINS.to(logits.device)[picks]
    return out
