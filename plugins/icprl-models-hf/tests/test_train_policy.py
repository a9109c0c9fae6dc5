"""GRPO training: constrained sampling, the policy-token mask, progress, safetensors checkpoints and resume."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest
import torch
from click.testing import CliRunner

from icprl_core.cli import cli
from icprl_core.prompting import Prompt
from icprl_models_hf.chat import ChatModel
from icprl_models_hf.grpo import grpo_loss
from icprl_models_hf.train_policy import GRPOConfig, RolloutPolicy, Turn, token_logprobs, train_policy


def test_constrained_sampling_only_writes_the_given_choices(chat_model):
    choices = ["Angle: 15, Power: 1", "Angle: 75, Power: 5", "Angle: 45, Power: 3"]
    ids = [chat_model.reply_ids(c) for c in choices]
    prompt = Prompt(system="s", text="throw")
    out = chat_model.generate_ids([prompt], n=6, temperature=1.0, top_p=1.0, max_new_tokens=30, seeds=[0], choices=ids)
    texts = {chat_model.tokenizer.decode(row) for row in out[0]}
    assert texts <= set(choices)


def test_constrained_sampling_refuses_a_codec_that_lists_no_actions(chat_model, tiny_model_path, toss):
    policy = RolloutPolicy(chat_model, GRPOConfig(envs=[toss], model=str(tiny_model_path), constrain_to_actions=True))
    unlisted = SimpleNamespace(format=str, parse=str)  # I-PHYRE's click times, say: no actions()
    with pytest.raises(ValueError, match="iphyre's codec does not enumerate its actions; drop constrain_to_actions"):
        policy.choices(SimpleNamespace(env="iphyre", codec=unlisted))


def test_token_logprobs_cover_the_policy_tokens_only(chat_model):
    prompt = Prompt(system="s", text="throw")
    encoded = chat_model.encode(prompt)
    turns = [Turn(encoded=encoded, ids=chat_model.reply_ids("ab")), Turn(encoded=encoded, ids=chat_model.reply_ids("abcd"))]
    logp, mask = token_logprobs(chat_model.model, chat_model, turns, temperature=1.0)
    assert mask.sum(-1).tolist() == [3.0, 5.0]  # reply tokens and end-of-turn, never prompt tokens
    with torch.no_grad():
        full = chat_model.model(**chat_model.collate([encoded], [turns[1].ids])).logits[0]
    width = len(encoded.ids) + len(turns[1].ids)
    expected = torch.log_softmax(full[width - 6:width - 1], -1).gather(-1, torch.tensor(turns[1].ids)[:, None])[:, 0]
    assert torch.allclose(logp[1], expected, atol=1e-4)
    assert (logp[0][:2] == 0).all()


def test_training_logs_checkpoints_and_resumes(tiny_model_path, toss, tmp_path):
    config = GRPOConfig(envs=[toss], model=str(tiny_model_path), tasks=1, steps=1, group=2, lr=1e-3, attempts=2,
                        constrain_to_actions=True, max_new_tokens=24, save_every=1)
    figures = train_policy(config, tmp_path)
    rows = [json.loads(line) for line in (tmp_path / "progress.jsonl").read_text().splitlines()]
    assert figures["steps"] == 1 and [r["step"] for r in rows] == [1]
    assert {"reward", "kl", "clip_fraction", "loss", "updated"} <= set(rows[0])
    assert (tmp_path / "model" / "model.safetensors").exists() and (tmp_path / "optimizer.safetensors").exists()
    assert json.loads((tmp_path / "state.json").read_text())["step"] == 1
    resumed = train_policy(config.model_copy(update={"steps": 2}), tmp_path)
    assert resumed["steps"] == 2 and len(resumed["rewards"]) == 1
    ChatModel(tmp_path / "model")  # the checkpoint is a loadable model folder
    with pytest.raises(ValueError, match="trained from"):
        train_policy(config.model_copy(update={"model": str(tmp_path / "model"), "steps": 3}), tmp_path)


def test_train_policy_command_refuses_a_bad_configuration(tiny_model_path, tmp_path):
    result = CliRunner().invoke(cli, ["train-policy", "--env", "toss", "--model", str(tiny_model_path),
                                      "--out", str(tmp_path), "--top-p", "2"])
    assert result.exit_code != 0 and "top_p" in result.output


def test_a_batch_reused_for_two_updates_is_clipped(tiny_model_path, toss, tmp_path, monkeypatch):
    """With updates = 2 the second update sees π_θ ≠ π_old: the reported clip fraction is > 0 and the reported loss
    is the clipped objective (checked token by token against min(ρA, clip(ρ, 1 ± ε)A)), not the plain ρA."""
    import icprl_models_hf.train_policy as module

    calls = []

    def spy(logp, logp_old, logp_ref, advantages, mask, **kwargs):
        parts = grpo_loss(logp, logp_old, logp_ref, advantages, mask, **kwargs)
        calls.append((logp.detach().clone(), logp_old, logp_ref, advantages, mask, kwargs, parts))
        return parts

    monkeypatch.setattr(module, "grpo_loss", spy)
    # seed 2: a group whose rollouts score differently, so the step updates (the tiny model's sampling is seeded)
    config = GRPOConfig(envs=[toss], model=str(tiny_model_path), tasks=1, steps=1, group=4, lr=0.05, attempts=3,
                        updates=2, constrain_to_actions=True, temperature=1.0, top_p=1.0, max_new_tokens=24, seed=2)
    train_policy(config, tmp_path)
    (row,) = [json.loads(line) for line in (tmp_path / "progress.jsonl").read_text().splitlines()]
    assert row["updated"] and len(calls) == 2
    first, second = calls
    assert torch.equal(first[0], first[1]) and first[6].clip_fraction == 0.0  # update 1: ρ = 1 everywhere
    logp, logp_old, logp_ref, adv, mask, kwargs, parts = second
    assert row["clip_fraction"] == parts.clip_fraction > 0 and row["loss"] == parts.loss.item()
    eps, beta, group = kwargs["epsilon"], kwargs["beta"], kwargs["group_size"]
    clipped = plain = 0.0
    for j in range(mask.shape[0]):
        tokens = [t for t in range(mask.shape[1]) if mask[j, t]]
        c = p = 0.0
        for t in tokens:
            rho, a = math.exp(logp[j, t] - logp_old[j, t]), float(adv[j])
            q = float(logp_ref[j, t] - logp[j, t])
            kl = math.exp(q) - q - 1
            c += min(rho * a, min(max(rho, 1 - eps), 1 + eps) * a) - beta * kl
            p += rho * a - beta * kl
        clipped += c / max(1, len(tokens))
        plain += p / max(1, len(tokens))
    assert row["loss"] == pytest.approx(-clipped / group, rel=1e-4, abs=1e-6)
    assert abs(-plain / group - row["loss"]) > 1e-3
