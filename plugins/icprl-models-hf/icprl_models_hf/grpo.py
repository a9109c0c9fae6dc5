"""Turn-Aware GRPO (paper, "Training Stage: Policy Model"; SPEC §7): the advantage and the loss, as pure functions.

Symbols: G rollouts i of one task, turns k (decisions) with rewards r_{i,k}; policy tokens t of turn k.
    R_{i,k} = Σ_{l≥k} γ_turn^{l−k} r_{i,l}                        (per-turn return)
    A_{i,k} = (R_{i,k} − mean_k) / std_k                           (standardized over the rollouts that have turn k)
    ρ_t = π_θ(o_t | ·) / π_old(o_t | ·),  applied with A_{i,k} on every token of turn k (γ_token = 1)
    J = 1/G Σ_i Σ_k 1/|o_{i,k}| Σ_t [min(ρ_t A, clip(ρ_t, 1−ε, 1+ε) A) − β · KL_t(π_θ ‖ π_ref)]
KL_t is the unbiased estimator exp(q) − q − 1 with q = log π_ref − log π_θ (as in DeepSeekMath's GRPO). A turn whose
std is 0 (every rollout scored alike) gets advantage 0, so a group without spread contributes no policy gradient.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

GAMMA_TURN = 0.95
CLIP_EPSILON = 0.2
BETA = 0.001


def turn_returns(rewards: Sequence[float], gamma_turn: float = GAMMA_TURN) -> list[float]:
    """R_k = Σ_{l≥k} γ_turn^{l−k} r_l for one trajectory."""
    out, running = [0.0] * len(rewards), 0.0
    for k in range(len(rewards) - 1, -1, -1):
        running = float(rewards[k]) + gamma_turn * running
        out[k] = running
    return out


def turn_advantages(group_rewards: Sequence[Sequence[float]], gamma_turn: float = GAMMA_TURN) -> list[list[float]]:
    """A_{i,k}: each rollout's per-turn return standardized against the group's returns at the same turn k.

    Population std; a turn that only one rollout reached, or where all returns are equal, gets 0."""
    returns = [turn_returns(r, gamma_turn) for r in group_rewards]
    advantages = [[0.0] * len(r) for r in returns]
    for k in range(max((len(r) for r in returns), default=0)):
        at_k = [(i, r[k]) for i, r in enumerate(returns) if len(r) > k]
        values = np.array([v for _, v in at_k])
        std = float(values.std()) if len(values) > 1 else 0.0
        if std <= 1e-8:
            continue
        mean = float(values.mean())
        for i, v in at_k:
            advantages[i][k] = (v - mean) / std
    return advantages


@dataclass(frozen=True)
class LossParts:
    loss: torch.Tensor
    kl: float
    clip_fraction: float


def grpo_loss(
    logp: torch.Tensor,
    logp_old: torch.Tensor,
    logp_ref: torch.Tensor,
    advantages: torch.Tensor,
    mask: torch.Tensor,
    group_size: int,
    epsilon: float = CLIP_EPSILON,
    beta: float = BETA,
) -> LossParts:
    """−J for a batch of turns: row j is one turn (its policy tokens where mask = 1), advantages[j] its A_{i,k}.

    Each turn's token terms are averaged over its own policy tokens, summed over the turns, divided by G."""
    mask = mask.float()
    ratio = torch.exp(logp - logp_old)
    adv = advantages[:, None]
    surrogate = torch.minimum(ratio * adv, torch.clamp(ratio, 1 - epsilon, 1 + epsilon) * adv)
    q = logp_ref - logp
    kl = torch.exp(q) - q - 1
    per_token = surrogate - beta * kl
    tokens = mask.sum(-1).clamp(min=1)
    per_turn = (per_token * mask).sum(-1) / tokens
    loss = -per_turn.sum() / group_size
    clipped = ((ratio - 1).abs() > epsilon).float()
    total = mask.sum().clamp(min=1)
    return LossParts(
        loss=loss,
        kl=float(((kl * mask).sum() / total).detach()),
        clip_fraction=float(((clipped * mask).sum() / total).detach()),
    )
