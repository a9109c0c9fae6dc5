"""A tiny random Qwen2.5-VL saved to a folder, so that tests and benchmarks run the real backends offline (SPEC §7).

Nothing is downloaded: the config has tiny sizes, the tokenizer is a byte-level BPE (any text round-trips, so any action
grammar does) with Qwen2's pre-tokenizer split (words, single digits, punctuation runs), and the image processor is
`Qwen2VLImageProcessorPil` capped at a few patches per image. By default the BPE has no merges: every byte is a token.
Given a `corpus`, it learns its merges from those texts (deterministic), as a real model's tokenizer did from its
own: prompts become about 4x shorter than in bytes, which is what makes training on full runner prompts cheap on a CPU
(attention is quadratic in their length).
"""

from __future__ import annotations

import pathlib
from collections.abc import Iterable

import torch
from tokenizers import Regex, Tokenizer, decoders, models, pre_tokenizers, trainers
from transformers import PreTrainedTokenizerFast, Qwen2_5_VLConfig, Qwen2_5_VLForConditionalGeneration
from transformers.models.qwen2_vl.image_processing_pil_qwen2_vl import Qwen2VLImageProcessorPil

from icprl_models_hf.chat import QWEN_CHAT_TEMPLATE

SPECIAL_TOKENS = [
    "<|endoftext|>",
    "<|im_start|>",
    "<|im_end|>",
    "<|vision_start|>",
    "<|vision_end|>",
    "<|image_pad|>",
    "<|video_pad|>",
]
PATCH = 14
MERGE = 2
MAX_IMAGE_PIXELS = (4 * PATCH * MERGE) ** 2  # at most 4x4 merged patches: 16 tokens per image
MIN_IMAGE_PIXELS = (PATCH * MERGE) ** 2
# Qwen2's pre-tokenizer pattern (its tokenizer.json): merges never cross a word, a digit or a punctuation run
QWEN2_SPLIT = (r"(?i:'s|'t|'re|'ve|'m|'ll|'d)|[^\r\n\p{L}\p{N}]?\p{L}+|\p{N}| ?[^\s\p{L}\p{N}]+[\r\n]*|\s*[\r\n]+"
               r"|\s+(?!\S)|\s+")
MAX_MERGES = 2048


def tiny_tokenizer(corpus: Iterable[str] | None = None, merges: int = MAX_MERGES) -> PreTrainedTokenizerFast:
    """Byte-level BPE over the 256 byte symbols with Qwen's special tokens; without a corpus no merges (every byte a
    token), with one at most `merges` merges learned from it."""
    alphabet = sorted(pre_tokenizers.ByteLevel.alphabet())
    tokenizer = Tokenizer(models.BPE(vocab={c: i for i, c in enumerate(alphabet)}, merges=[]))
    tokenizer.pre_tokenizer = pre_tokenizers.Sequence([
        pre_tokenizers.Split(Regex(QWEN2_SPLIT), behavior="isolated"),
        pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=False),
    ])
    tokenizer.decoder = decoders.ByteLevel()
    if corpus is not None:
        trainer = trainers.BpeTrainer(vocab_size=len(alphabet) + merges, initial_alphabet=alphabet,
                                      show_progress=False)
        tokenizer.train_from_iterator(corpus, trainer)
    tokenizer.add_special_tokens(SPECIAL_TOKENS)
    fast = PreTrainedTokenizerFast(
        tokenizer_object=tokenizer,
        bos_token=None,
        eos_token="<|im_end|>",
        pad_token="<|endoftext|>",
        extra_special_tokens={"image_token": "<|image_pad|>", "video_token": "<|video_pad|>"},
    )
    fast.chat_template = QWEN_CHAT_TEMPLATE
    return fast


def tiny_config(tokenizer: PreTrainedTokenizerFast) -> Qwen2_5_VLConfig:
    ids = tokenizer.convert_tokens_to_ids
    text = {
        "vocab_size": len(tokenizer),
        "hidden_size": 64,
        "intermediate_size": 128,
        "num_hidden_layers": 2,
        "num_attention_heads": 4,
        "num_key_value_heads": 2,
        "max_position_embeddings": 32768,
        "rope_parameters": {"rope_type": "default", "rope_theta": 10000.0, "mrope_section": [2, 3, 3]},
        "bos_token_id": ids("<|endoftext|>"),
        "eos_token_id": ids("<|im_end|>"),
        "pad_token_id": ids("<|endoftext|>"),
    }
    vision = {
        "depth": 1,
        "hidden_size": 32,
        "intermediate_size": 64,
        "num_heads": 2,
        "patch_size": PATCH,
        "spatial_merge_size": MERGE,
        "temporal_patch_size": 2,
        "window_size": PATCH * MERGE * 4,
        "out_hidden_size": 64,
        "fullatt_block_indexes": [0],
    }
    return Qwen2_5_VLConfig(
        text_config=text,
        vision_config=vision,
        image_token_id=ids("<|image_pad|>"),
        video_token_id=ids("<|video_pad|>"),
        vision_start_token_id=ids("<|vision_start|>"),
        vision_end_token_id=ids("<|vision_end|>"),
    )


def save_tiny_qwen(path: pathlib.Path, seed: int = 0, corpus: Iterable[str] | None = None) -> pathlib.Path:
    """Write a tiny random Qwen2.5-VL (config, safetensors weights, tokenizer, image processor, chat template) to
    `path`, loadable offline with `from_pretrained` and by the `hf` backends (`--model PATH`); its tokenizer's merges
    learned from `corpus` when one is given."""
    path = pathlib.Path(path)
    path.mkdir(parents=True, exist_ok=True)
    tokenizer = tiny_tokenizer(corpus)
    torch.manual_seed(seed)
    model = Qwen2_5_VLForConditionalGeneration(tiny_config(tokenizer))
    model.generation_config.eos_token_id = tokenizer.eos_token_id
    model.generation_config.pad_token_id = tokenizer.pad_token_id
    model.save_pretrained(path, safe_serialization=True)
    tokenizer.save_pretrained(path)
    Qwen2VLImageProcessorPil(
        min_pixels=MIN_IMAGE_PIXELS, max_pixels=MAX_IMAGE_PIXELS, patch_size=PATCH, merge_size=MERGE
    ).save_pretrained(path)
    (path / "chat_template.jinja").write_text(QWEN_CHAT_TEMPLATE)
    return path
