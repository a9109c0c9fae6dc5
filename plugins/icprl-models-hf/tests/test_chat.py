"""The tiny model loads offline and ChatModel generates batched, reproducible, context-fitted samples."""

from __future__ import annotations

import pytest
from transformers import AutoModelForImageTextToText, AutoTokenizer

from icprl_models_hf.chat import ChatModel, ContextOverflow


def test_tiny_model_loads_with_from_pretrained(tiny_model_path):
    model = AutoModelForImageTextToText.from_pretrained(tiny_model_path)
    tokenizer = AutoTokenizer.from_pretrained(tiny_model_path)
    assert model.config.model_type == "qwen2_5_vl"
    assert (tiny_model_path / "model.safetensors").exists()
    text = 'Cell: 12, Radius: 3 [{"time": 1.5, "index": 0}] [shoot(angle=45, power=0.5)]'
    assert tokenizer.decode(tokenizer(text)["input_ids"]) == text


def test_generate_n_samples_per_prompt_reproducibly(chat_model, prompt_with_history):
    prompts = [prompt_with_history, prompt_with_history.within(1)]
    first = chat_model.generate(prompts, n=3, temperature=0.7, top_p=0.95, max_new_tokens=6, seed=5)
    again = chat_model.generate(prompts, n=3, temperature=0.7, top_p=0.95, max_new_tokens=6, seed=5)
    assert [len(samples) for samples in first] == [3, 3]
    assert first == again
    assert len(set(first[0])) > 1  # sampled, not copies


def test_greedy_rows_are_identical_and_temperatures_are_per_prompt(chat_model, prompt_with_history):
    greedy = chat_model.generate([prompt_with_history], n=2, temperature=0.0, top_p=1.0, max_new_tokens=6)
    assert greedy[0][0] == greedy[0][1]
    mixed = chat_model.generate([prompt_with_history] * 2, n=1, temperature=[0.0, 1.0], top_p=1.0,
                                max_new_tokens=6, seed=1)
    assert mixed[0][0] == greedy[0][0]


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
