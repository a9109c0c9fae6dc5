"""Turn-aware advantages and the GRPO loss against hand-computed values."""

from __future__ import annotations

import math

import pytest
import torch

from icprl_models_hf.grpo import grpo_loss, turn_advantages, turn_returns


def test_turn_returns_discount_later_rewards():
    assert turn_returns([0, 0, 1], gamma_turn=0.5) == [0.25, 0.5, 1.0]
    assert turn_returns([1], gamma_turn=0.95) == [1.0]
    assert turn_returns([], gamma_turn=0.95) == []


def test_turn_advantages_standardize_per_turn_over_the_rollouts_that_reached_it():
    # rollout 0 solves at turn 2, rollout 1 at turn 1 (its episode ends), rollout 2 never (3 turns)
    adv = turn_advantages([[0, 1], [1], [0, 0, 0]], gamma_turn=0.5)
    # turn 1 returns: 0.5, 1, 0 -> mean 0.5, population std sqrt(1/6)
    s = math.sqrt(1 / 6)
    assert adv[0][0] == pytest.approx(0.0)
    assert adv[1][0] == pytest.approx(0.5 / s)
    assert adv[2][0] == pytest.approx(-0.5 / s)
    # turn 2 returns: 1 (rollout 0), 0 (rollout 2) -> +1, -1
    assert adv[0][1] == pytest.approx(1.0) and adv[2][1] == pytest.approx(-1.0)
    # turn 3: only rollout 2 reached it -> no signal
    assert adv[2][2] == 0.0


def test_a_group_without_spread_gets_zero_advantages():
    assert turn_advantages([[0, 0], [0, 0]]) == [[0.0, 0.0], [0.0, 0.0]]
    assert turn_advantages([[1], [1], [1]]) == [[0.0], [0.0], [0.0]]


def test_loss_by_hand_with_clipping_kl_and_masking():
    logp = torch.tensor([[math.log(0.6), math.log(0.5), 0.0], [math.log(0.2), 0.0, 0.0]])
    logp_old = torch.tensor([[math.log(0.4), math.log(0.5), 0.0], [math.log(0.4), 0.0, 0.0]])
    logp_ref = logp_old.clone()
    mask = torch.tensor([[1, 1, 0], [1, 0, 0]])
    adv = torch.tensor([1.0, -2.0])
    parts = grpo_loss(logp, logp_old, logp_ref, adv, mask, group_size=2, epsilon=0.2, beta=0.1)
    # turn 0: ratios 1.5 (clipped to 1.2) and 1.0 with A = 1: min terms 1.2 and 1.0
    # KL_t = exp(q) - q - 1, q = log(ref/new): token 1: q = log(0.4/0.6); token 2: 0
    kl1 = (0.4 / 0.6) - math.log(0.4 / 0.6) - 1
    turn0 = ((1.2 - 0.1 * kl1) + (1.0 - 0.0)) / 2
    # turn 1: ratio 0.5 with A = -2: min(-1.0, clip(0.5)=0.8 * -2 = -1.6) = -1.6; q = log(0.4/0.2)
    kl2 = 2.0 - math.log(2.0) - 1
    turn1 = -1.6 - 0.1 * kl2
    assert parts.loss.item() == pytest.approx(-(turn0 + turn1) / 2, rel=1e-5)
    assert parts.clip_fraction == pytest.approx(2 / 3)
    assert parts.kl == pytest.approx((kl1 + 0 + kl2) / 3, rel=1e-5)


def test_loss_gradient_pushes_up_tokens_with_positive_advantage():
    logp = torch.tensor([[math.log(0.5)]], requires_grad=True)
    parts = grpo_loss(logp, logp.detach(), logp.detach(), torch.tensor([1.0]), torch.ones(1, 1), group_size=1)
    parts.loss.backward()
    assert logp.grad.item() < 0  # descending the loss raises log π
