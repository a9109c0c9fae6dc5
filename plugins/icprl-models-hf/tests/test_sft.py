"""Policy SFT: conversations rebuilt from real runs equal what the runner showed, the single set, training, LoRA,
GRPO from an SFT checkpoint, and both world-model trainers on data curated without frames."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from icprl_core import hookimpl
from icprl_core.bench import BenchConfig, run_bench
from icprl_core.builtins.mock import MockPolicy
from icprl_core.cli import cli
from icprl_core.curate import CurateConfig, curate, load_examples
from icprl_core.models import AgentConfig, SearchConfig
from icprl_core.plugins import registry
from icprl_core.prompting import vla_prompt
from icprl_core.results import EPISODES, ResultsFile
from icprl_models_hf.chat import ChatModel
from icprl_models_hf.sft import SFTConfig, train_sft
from icprl_models_hf.sft_data import from_curated, from_runs, load_conversations, turn_prompt
from icprl_models_hf.train_policy import GRPOConfig, Trainer, train_policy


class RecordingMock(MockPolicy):
    """DeepPHY's MOCK answers, shown the images (as a VLM policy is), keeping every request the runner made."""

    uses_images = True
    requests: list = []

    def propose(self, requests, n):
        RecordingMock.requests += list(requests)
        return super().propose(requests, n)


@pytest.fixture(scope="module")
def recording_policy():
    reg = registry()
    if "recording-mock" not in reg.names("policies"):
        plugin = types.SimpleNamespace(
            icprl_register_policies=hookimpl(lambda register: register("recording-mock", RecordingMock)))
        reg.register_plugin(plugin, "recording-mock")
    return "recording-mock"


def expert_run(out, env, policy, tasks, split="test"):
    RecordingMock.requests = []
    agent = AgentConfig(policy=policy, world_model="oracle", search=SearchConfig(samples=2, budget=2))
    run_bench(BenchConfig(envs=[env], split=split, tasks=tasks, agent=agent), out)
    return out


@pytest.fixture(scope="module")
def iphyre_run(tmp_path_factory, recording_policy):
    pytest.importorskip("icprl_envs_phyre")
    out = expert_run(tmp_path_factory.mktemp("run"), "iphyre", recording_policy, tasks=4)
    return out, list(RecordingMock.requests)


def test_solved_episodes_become_the_conversations_the_runner_showed(iphyre_run, chat_model, tmp_path):
    run, requests = iphyre_run
    records = ResultsFile(run / EPISODES).load()
    manifest = from_runs([run], tmp_path)
    conversations = load_conversations(tmp_path)
    solved = [r for r in records if r.solved]
    assert manifest["conversations"] == len(solved) == len(conversations)
    assert manifest["unsolved"] == len(records) - len(solved) and manifest["mismatched"] == 0
    longest = max(conversations, key=lambda c: c.attempts)
    assert longest.attempts >= 3  # several failed attempts in context before the solving one
    record = next(r for r in records if r.task_id == longest.task_id)
    shown = [q for q in requests if q.task_id == longest.task_id]
    assert len(shown) == len(longest.turns) == record.attempts_used
    for turn, request, attempt in zip(longest.turns, shown, record.attempts):
        assert turn.answer == attempt.action_text and turn.solved == attempt.solved
        rebuilt, given = turn_prompt(tmp_path, turn), vla_prompt(request)
        assert chat_model.encode(rebuilt).ids == chat_model.encode(given).ids  # token for token, images included
        assert rebuilt.text == given.text and rebuilt.system == given.system
        assert [im.label for im in rebuilt.images] == [im.label for im in given.images]
        for a, b in zip(rebuilt.images, given.images):
            assert np.array_equal(a.pixels, b.pixels) and a.keep == b.keep
    # the observation shown and the keyframes of the failed attempts are the recorded ones
    assert np.array_equal(turn_prompt(tmp_path, longest.turns[0]).images[0].pixels, shown[0].observation.image)
    last = turn_prompt(tmp_path, longest.turns[-1])
    frames = [im.pixels for im in last.images if "frame" in im.label]
    expected = [f for entry in shown[-1].history for f in entry.keyframes]
    assert len(frames) == len(expected) > 0 and all(np.array_equal(a, b) for a, b in zip(frames, expected))


@pytest.fixture(scope="module")
def curated_without_frames(tmp_path_factory):
    pytest.importorskip("icprl_envs_phyre")
    out = tmp_path_factory.mktemp("curated")
    curate(CurateConfig(envs=["iphyre"], tasks=2, cap=2, frames=False), out)
    return out


def test_single_set_is_first_attempt_successes_capped(curated_without_frames, tmp_path):
    manifest = from_curated(curated_without_frames, tmp_path, cap=3)
    conversations = load_conversations(tmp_path)
    assert manifest["kind"] == "single" and len(conversations) == 3 == manifest["conversations"]
    assert len({c.task_id for c in conversations}) == 2  # the cap spreads over the tasks
    for c in conversations:
        (turn,) = c.turns
        assert c.attempts == 1 and turn.attempt == 1 and turn.solved and "None yet." in turn.text


def test_sft_command_trains_checkpoints_and_resumes(iphyre_run, tiny_model_path, tmp_path):
    run, _ = iphyre_run
    args = ["train-policy", "--method", "sft", "--runs", str(run), "--model", str(tiny_model_path),
            "--out", str(tmp_path), "--steps", "2", "--batch-size", "2", "--lr", "1e-3", "--save-every", "1"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "data" / "manifest.json").exists() and (tmp_path / "model" / "model.safetensors").exists()
    state = json.loads((tmp_path / "state.json").read_text())
    assert state["method"] == "sft" and state["step"] == 2
    result = CliRunner().invoke(cli, args[:9] + ["--steps", "3"] + args[11:])
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in (tmp_path / "progress.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [1, 2, 3] and all(np.isfinite(r["loss"]) for r in rows)


def test_the_linear_schedule_falls_from_lr_to_zero_over_the_steps(iphyre_run, tiny_model_path, tmp_path):
    data = tmp_path / "data"
    from_runs([iphyre_run[0]], data)
    rates = {}
    for schedule in ("constant", "linear"):
        config = SFTConfig(data=str(data), model=str(tiny_model_path), steps=4, batch_size=1, lr=1e-3,
                           schedule=schedule)
        rows = []
        train_sft(config, tmp_path / schedule, on_step=rows.append)
        rates[schedule] = [row["lr"] for row in rows]
    assert rates["constant"] == [1e-3] * 4
    assert rates["linear"] == pytest.approx([1e-3, 0.75e-3, 0.5e-3, 0.25e-3])


def test_lora_trains_an_adapter_and_saves_a_merged_model(iphyre_run, tiny_model_path, tmp_path):
    pytest.importorskip("peft")
    data = tmp_path / "data"
    from_runs([iphyre_run[0]], data)
    config = SFTConfig(data=str(data), model=str(tiny_model_path), steps=1, batch_size=2, lr=1e-2, lora=True,
                       lora_rank=4)
    train_sft(config, tmp_path / "ckpt")
    assert (tmp_path / "ckpt" / "adapter" / "adapter_model.safetensors").exists()
    merged, base = ChatModel(tmp_path / "ckpt" / "model"), ChatModel(tiny_model_path)
    names = [n for n, _ in merged.model.named_parameters() if "q_proj.weight" in n and "visual" not in n]
    changed = dict(merged.model.named_parameters())[names[0]]
    assert not torch.equal(changed, dict(base.model.named_parameters())[names[0]])
    resumed = train_sft(config.model_copy(update={"steps": 2}), tmp_path / "ckpt")
    assert resumed["steps"] == 2 and len(resumed["losses"]) == 1


def _parse_rate(chat, env, requests) -> float:
    prompts = [vla_prompt(r) for r in requests]
    answers = chat.generate(prompts, n=4, temperature=0.7, top_p=0.95, max_new_tokens=24,
                            seeds=[r.seed for r in requests])
    ok = 0
    for row in answers:
        for text in row:
            try:
                env.codec.parse(text)
                ok += 1
            except ValueError:
                pass
    return ok / sum(len(row) for row in answers)


def test_grpo_from_an_sft_checkpoint_keeps_it_as_reference_and_keeps_the_parse_rate(
        tiny_model_path, toss, recording_policy, tmp_path):
    run = expert_run(tmp_path / "run", toss, recording_policy, tasks=4, split="train")
    requests = list(RecordingMock.requests)
    from_runs([run], tmp_path / "data")
    train_sft(SFTConfig(data=str(tmp_path / "data"), model=str(tiny_model_path), epochs=80, batch_size=4, lr=3e-3,
                        save_every=10**6), tmp_path / "sft")
    env = registry().make_environment(toss)
    sft_rate = _parse_rate(ChatModel(tmp_path / "sft" / "model"), env, requests[:4])
    assert sft_rate >= 0.5  # from ~0 for the random model
    config = GRPOConfig(envs=[toss], model=str(tiny_model_path), init=str(tmp_path / "sft"), tasks=1, steps=2,
                        group=2, attempts=2, max_new_tokens=24, lr=1e-6, save_every=1)
    trainer = Trainer(config, tmp_path / "grpo")
    sft = ChatModel(tmp_path / "sft" / "model").model.state_dict()
    for name, value in trainer.reference.state_dict().items():  # π_ref and the start are the SFT model
        assert torch.equal(value, sft[name])
        assert torch.equal(trainer.chat.model.state_dict()[name], sft[name])
    del trainer
    figures = train_policy(config, tmp_path / "grpo")
    assert figures["steps"] == 2
    grpo_rate = _parse_rate(ChatModel(tmp_path / "grpo" / "model"), env, requests[:4])
    assert grpo_rate >= sft_rate - 0.25


def test_both_world_model_trainers_accept_data_curated_without_frames(curated_without_frames, tiny_model_path,
                                                                    tmp_path):
    lines = (curated_without_frames / "examples.jsonl").read_text().splitlines()
    assert lines and all(json.loads(line)["frames"] == [] for line in lines)
    from icprl_models_hf.wm_training import train_world_model as train_hf

    figures = train_hf(curated_without_frames, tmp_path / "hf", model=str(tiny_model_path), batch_size=4)
    assert figures["examples"] == len(lines) and np.isfinite(figures["loss_last"])
    torch_trainer = pytest.importorskip("icprl_models_torch.train")
    result = torch_trainer.train_world_model(curated_without_frames, tmp_path / "torch", epochs=1, channels=8,
                                             text_dim=8, hidden=16)
    assert result["train_examples"] > 0


def test_single_set_takes_the_first_decisions_only(tmp_path):
    pytest.importorskip("icprl_envs_cutrope")
    data = tmp_path / "curated"
    curate(CurateConfig(envs=["cutrope"], tasks=8, cap=4, frames=False, states="solutions"), data)
    examples = load_examples(data)
    assert any(e.prefix and e.label for e in examples)  # later decisions exist and solve, but are not first turns
    first = [e for e in examples if e.label and not e.prefix]
    manifest = from_curated(data, tmp_path / "sft")
    assert manifest["capped_from"] == len(first) and manifest["mismatched"] == 0
