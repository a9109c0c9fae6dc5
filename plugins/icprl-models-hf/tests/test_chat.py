"""The tiny model loads offline (its tokenizer round-trips any text, with or without learned merges) and ChatModel
generates batched, reproducible, context-fitted samples."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch
from transformers import AutoModelForImageTextToText, AutoTokenizer

from icprl_core.plugins import registry
from icprl_core.prompting import Prompt
from icprl_models_hf.chat import BadOption, ChatModel, ContextOverflow
from icprl_models_hf.tiny import tiny_tokenizer


def test_tiny_model_loads_with_from_pretrained(tiny_model_path):
    model = AutoModelForImageTextToText.from_pretrained(tiny_model_path)
    tokenizer = AutoTokenizer.from_pretrained(tiny_model_path)
    assert model.config.model_type == "qwen2_5_vl"
    assert (tiny_model_path / "model.safetensors").exists()
    text = 'Cell: 12, Radius: 3 [{"time": 1.5, "index": 0}] [shoot(angle=45, power=0.5)]'
    assert tokenizer.decode(tokenizer(text)["input_ids"]) == text


def test_tiny_tokenizer_learns_merges_from_a_corpus_deterministically_and_still_round_trips_any_text():
    corpus = ["The ball is centred in the cell you choose. Answer in exactly this format:\nCell: N, Radius: R",
              "Attempt 1: Cell: 34, Radius: 6 -> Failed (progress 0.00)."] * 5
    merged, again, plain = tiny_tokenizer(corpus), tiny_tokenizer(corpus), tiny_tokenizer()
    assert merged.get_vocab() == again.get_vocab()
    assert len(plain(corpus[0])["input_ids"]) == len(corpus[0].encode())  # no merges: a token per byte
    assert len(merged(corpus[0])["input_ids"]) < len(corpus[0]) / 3
    assert merged.convert_ids_to_tokens(merged("Cell: 640")["input_ids"])[-3:] == ["6", "4", "0"]  # digit by digit
    unseen = 'Zoë {"time": 12.75, "index": 3}\t✓'
    assert merged.decode(merged(unseen)["input_ids"]) == unseen


def test_generate_n_samples_per_prompt_reproducibly(chat_model, prompt_with_history):
    prompts = [prompt_with_history, prompt_with_history.within(1)]
    first = chat_model.generate(prompts, n=3, temperature=0.7, top_p=0.95, max_new_tokens=6, seeds=[5, 6])
    again = chat_model.generate(prompts, n=3, temperature=0.7, top_p=0.95, max_new_tokens=6, seeds=[5, 6])
    assert [len(samples) for samples in first] == [3, 3]
    assert first == again
    assert len(set(first[0])) > 1  # sampled, not copies


def test_greedy_rows_are_identical_and_temperatures_are_per_prompt(chat_model, prompt_with_history):
    greedy = chat_model.generate([prompt_with_history], n=2, temperature=0.0, top_p=1.0, max_new_tokens=6)
    assert greedy[0][0] == greedy[0][1]
    mixed = chat_model.generate([prompt_with_history] * 2, n=1, temperature=[0.0, 1.0], top_p=1.0,
                                max_new_tokens=6, seeds=[1, 2])
    assert mixed[0][0] == greedy[0][0]


def test_a_prompts_samples_depend_on_its_seed_only_not_on_its_batch(chat_model, prompt_with_history):
    """Alone, first or last in a batch, with other prompts of other lengths, with more samples: the same samples."""
    other = Prompt(system="another system prompt", text="a longer, different question " * 4)
    short = prompt_with_history.within(1)
    kwargs = {"temperature": 1.0, "top_p": 0.95, "max_new_tokens": 12}
    alone = chat_model.generate([prompt_with_history], n=4, seeds=[7], **kwargs)[0]
    assert len(set(alone)) > 1
    batched = chat_model.generate([other, short, prompt_with_history], n=4, seeds=[1, 2, 7], **kwargs)
    assert batched[2] == alone
    assert chat_model.generate([prompt_with_history, other], n=6, seeds=[7, 1], **kwargs)[0][:4] == alone
    assert chat_model.generate([short], n=4, seeds=[2], **kwargs)[0] == batched[1]
    assert chat_model.generate([prompt_with_history], n=4, seeds=[8], **kwargs)[0] != alone
    with pytest.raises(ValueError, match="one seed per prompt"):
        chat_model.generate([prompt_with_history], n=1, seeds=[1, 2], **kwargs)


def test_context_fitting_drops_oldest_history_images_never_the_observation(tiny_model_path, prompt_with_history):
    model = ChatModel(tiny_model_path)
    full = model.encode(prompt_with_history)
    assert full.images_kept == 3
    model.max_context = len(full.ids) - 1
    assert model.encode(prompt_with_history).images_kept == 2
    model.max_context = len(model.encode(prompt_with_history.within(1)).ids)
    assert model.encode(prompt_with_history).images_kept == 1
    with pytest.raises(ContextOverflow, match="current observation"):
        model.encode(prompt_with_history, reserve=1)


def test_bad_arguments_are_refused(tiny_model_path, chat_model, prompt_with_history, tmp_path):
    with pytest.raises(FileNotFoundError):
        ChatModel(tmp_path)
    with pytest.raises(ValueError, match="dtype"):
        ChatModel(tiny_model_path, dtype="int3")
    with pytest.raises(ValueError, match="temperature"):
        chat_model.generate([prompt_with_history], n=1, temperature=[0.5, 0.5], top_p=1.0, max_new_tokens=2)


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the refusal where no GPU is present")
def test_cuda_without_a_gpu_is_refused_in_one_line(tiny_model_path, tmp_path):
    with pytest.raises(BadOption, match="no CUDA GPU"):
        ChatModel(tiny_model_path, device="cuda")
    if "phyre" not in registry().names("environments"):
        pytest.skip("the command-line check needs icprl-envs-phyre installed")
    result = subprocess.run([sys.executable, "-m", "icprl_core", "bench", "--env", "phyre", "--policy", "hf", "--model",
                             str(tiny_model_path), "--policy-option", "device=cuda", "--tasks", "1",
                             "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=300)
    assert result.returncode != 0 and "no CUDA GPU" in result.stderr and "Traceback" not in result.stderr


def test_bfloat16_runs_on_cpu(tiny_model_path, prompt_with_history):
    model = ChatModel(tiny_model_path, dtype="bfloat16")
    assert model.model.dtype == torch.bfloat16
    out = model.generate([prompt_with_history], n=2, temperature=1.0, top_p=0.95, max_new_tokens=4, seeds=[0])
    assert len(out[0]) == 2
