"""The `torch` world model: p_succ for (observation, action text) queries, batched, stochastic under temperature."""

from __future__ import annotations

import hashlib
import re
import weakref
from collections import OrderedDict
from collections.abc import Callable, Sequence

import numpy as np
import torch

from icprl_core.models import DecisionRequest, Prediction, WorldModelQuery
from icprl_core.validation import integer
from icprl_models_torch import checkpoint
from icprl_models_torch.model import (BINS, Ensemble, Routed, WorldModelNet, by_network, encode_images, encode_text,
                                      members, mixture, sample_p)


DECIMAL = re.compile(r"\d+\.\d+")
ROWS = 16  # rows of every pass through a network's linear layers (the last one padded): see bin_logits
REMEMBERED = 65_536  # (observation, action) logits a TorchWorldModel keeps by default, least recently asked dropped


def count(name: str, value: object, least: int = 0) -> int:
    """An integer option of at least `least` (`icprl_core.validation.integer`), or one line naming it."""
    number = integer(name, value)
    if number < least:
        raise ValueError(f"{name} must be non-negative, got {number}" if least == 0 else
                         f"{name} must be at least {least}, got {number}")
    return number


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
    """Loads a checkpoint (`model=NAME` of a shipped one, `all` say, or `model=PATH`; default: `phyre-iphyre`);
    remembers the logits of up to `remember` (observation, action) pairs (0: none). It runs on `threads` torch
    threads, 1 unless given, not the share of the cores an executor gives a worker: the answers' low bits depend on
    the thread count (bin_logits), and a run's records must not depend on the number of workers (`threads=0` leaves
    torch's own count, that share, and with it that dependence)."""

    uses_images = True

    def __init__(self, model: str | None = None, device: str = "cpu", threads: int = 1,
                 remember: int = REMEMBERED) -> None:
        self.remember, self.threads = count("remember", remember), count("threads", threads)
        self.path = checkpoint.resolve(model or None)
        self.net, self.meta = checkpoint.load(self.path)
        self.device = torch.device(device)
        self.net.to(self.device)
        self.remembered: OrderedDict[bytes, dict[str, torch.Tensor]] = OrderedDict()

    @torch.no_grad()
    def logits(self, pairs: Sequence[tuple[DecisionRequest, str]]) -> torch.Tensor:
        """`bin_logits` of the pairs, remembered per observation: where attempts restart from one scene (PHYRE,
        I-PHYRE) the policy ranks the same actions, and a search asks about the same candidates, at every attempt."""
        seen = {scene(request): request for request, _ in pairs}  # hash each observation once
        digests = {ident: observation_key(request) for ident, request in seen.items()}
        keys = [digests[scene(request)] for request, _ in pairs]
        missing: dict[tuple[bytes, str], tuple[DecisionRequest, str]] = {}
        for key, (request, text) in zip(keys, pairs):
            if text not in self.remembered.get(key, {}):
                missing[key, text] = (request, text)
        if missing:
            if self.threads and torch.get_num_threads() != self.threads:  # an executor sets its share per batch
                torch.set_num_threads(self.threads)
            fresh = bin_logits(self.net, list(missing.values()), self.device)
            for (key, text), row in zip(missing, fresh):
                self.remembered.setdefault(key, {})[text] = row
        out = torch.stack([self.remembered[key][text] for key, (_, text) in zip(keys, pairs)])
        for key in dict.fromkeys(keys):
            self.remembered.move_to_end(key)
        held = sum(map(len, self.remembered.values()))
        while held > self.remember and self.remembered:
            held -= len(self.remembered.popitem(last=False)[1])
        return out

    @torch.no_grad()
    def predict(self, queries: Sequence[WorldModelQuery]) -> list[Prediction]:
        if not queries:
            return []
        logits = self.logits([(q.request, q.action_text) for q in queries])
        temperatures = torch.tensor([q.temperature for q in queries], dtype=torch.float32, device=self.device)
        uniforms = torch.tensor([np.random.default_rng(q.seed).random() for q in queries], dtype=torch.float32,
                                device=self.device)
        p = sample_p(logits, temperatures, uniforms).clamp(0.0, 1.0).cpu().tolist()
        return [Prediction(p_succ=v, text=f"predicted success probability {v:.2f}") for v in p]


_LOADED: weakref.WeakValueDictionary[tuple, TorchWorldModel] = weakref.WeakValueDictionary()


def shared(model: str | None = None, device: str = "cpu", threads: int = 1,
           remember: int = REMEMBERED) -> TorchWorldModel:
    """The world model `torch` as the registry builds it: one TorchWorldModel per process for each checkpoint (its
    files as they are on disk) and options, while something holds it. The policy `torch` ranks through the same one,
    so with one checkpoint for both (the project's own agent) the network is loaded once and the search's questions
    about the policy's candidates cost no pass; the answers are the same bits either way (`bin_logits`)."""
    path = checkpoint.resolve(model or None)
    key = (str(path.resolve()), checkpoint.fingerprint(path), str(device), count("threads", threads),
           count("remember", remember))
    world_model = _LOADED.get(key)
    if world_model is None:
        world_model = _LOADED[key] = TorchWorldModel(model, device=device, threads=threads, remember=remember)
    return world_model


def digest(model: str | None = None, **_options: object) -> str:
    """What the world model's `model` resolves to (its run's provenance: the checkpoint's weights, configs and
    routes)."""
    return checkpoint.digest(model or None)


def scene(request: DecisionRequest) -> tuple[int, str]:
    """A decision's observation object and env: what observation_key hashes, unhashed."""
    return id(request.observation), request.env


def observation_key(request: DecisionRequest) -> bytes:
    """What the network reads of a decision besides the action: the env, the annotated image and the text state."""
    o = request.observation
    digest = hashlib.blake2b(request.env.encode(), digest_size=16)
    digest.update(str(o.annotated.shape).encode())
    digest.update(np.ascontiguousarray(o.annotated).tobytes())
    digest.update(o.text.encode())
    return digest.digest()


@torch.no_grad()
def bin_logits(net: WorldModelNet | Ensemble | Routed, pairs: Sequence[tuple[DecisionRequest, str]],
               device: torch.device) -> torch.Tensor:
    """The network's p_succ bin logits (N, 11) for (decision, action text) pairs: what the world model samples from
    and the policy ranks by (an ensemble's: its members' mixture; a routed checkpoint's: each pair's env's network,
    `network_logits`)."""
    groups = by_network(net, [request.env for request, _ in pairs])
    if len(groups) == 1:
        return network_logits(groups[0][0], pairs, device)
    out = torch.empty(len(pairs), len(BINS), device=device)
    for network, ix in groups:
        out[ix] = network_logits(network, [pairs[i] for i in ix], device)
    return out


@torch.no_grad()
def network_logits(net: WorldModelNet | Ensemble, pairs: Sequence[tuple[DecisionRequest, str]],
                   device: torch.device) -> torch.Tensor:
    """One network's bin logits of the pairs. The pairs of one decision share an observation, whose image and text
    state each member encodes once.

    A pair's logits must not depend on which pairs share its pass, since that depends on the batch, the worker and
    what is remembered: the CPU kernels of a linear layer or a 1-d convolution give a row low bits that depend on the
    number of rows in the pass (7 rows and 300 differed by 4e-6) and on the thread count (4 threads and 1 differed;
    the world model fixes `threads`). So the state texts and the pairs go through in passes of exactly ROWS rows, the
    last one padded with zeros. The image encoder's convolutions give each image the same bits in any batch."""
    config = net.config
    slots: dict[int, int] = {}
    observations = []
    for request, _ in pairs:
        key = id(request.observation)
        if key not in slots:
            slots[key] = len(observations)
            observations.append(request.observation)
    images = encode_images([o.annotated for o in observations], config.image_size).to(device)
    state_tokens = (encode_text([o.text for o in observations], config.state_length).to(device)
                    if config.state_length else None)
    index = torch.tensor([slots[id(request.observation)] for request, _ in pairs], device=device)
    texts = encode_text([query_text(request.env, text, config.action_decimals) for request, text in pairs],
                        config.text_length).to(device)
    return mixture([score_pairs(member, images, state_tokens, index, texts) for member in members(net)])


def score_pairs(member: WorldModelNet, images: torch.Tensor, state_tokens: torch.Tensor | None, index: torch.Tensor,
                texts: torch.Tensor) -> torch.Tensor:
    """One network's bin logits of the pairs (`index`: each pair's observation) in passes of ROWS rows."""
    features = member.encode_image(images)
    if state_tokens is None:
        return in_passes(lambda rows, text: member.score(features[rows], text), index, texts)
    states = in_passes(member.read_state, state_tokens)
    return in_passes(lambda rows, text: member.score(features[rows], text, states[rows]), index, texts)


def in_passes(fn: Callable[..., torch.Tensor], *rows: torch.Tensor) -> torch.Tensor:
    """fn over aligned row tensors in passes of exactly ROWS rows (the last one padded with zero rows, whose
    outputs are dropped): the same rows give the same bits however many come with them."""
    out = []
    for i in range(0, len(rows[0]), ROWS):
        part = [r[i : i + ROWS] for r in rows]
        real = len(part[0])
        if real < ROWS:
            part = [torch.cat([p, p.new_zeros((ROWS - real, *p.shape[1:]))]) for p in part]
        out.append(fn(*part)[:real])
    return torch.cat(out)
