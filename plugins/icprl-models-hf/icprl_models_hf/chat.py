"""A local image-text-to-text model behind one batched `generate`, built from the core's backend-neutral `Prompt`s.

Every backend of this distribution (policy, world model, GRPO) goes through `ChatModel`, so that message layout,
context fitting and sampling are done once. Sequences are left-padded: generation appends on the right, and training
reads the reply tokens at the right end of each row.
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import transformers
from PIL import Image
from transformers import AutoImageProcessor, AutoModelForImageTextToText, AutoProcessor, AutoTokenizer, LogitsProcessor

from icprl_core.models import Answer, Usage
from icprl_core.prompting import Prompt
from icprl_core.seeds import derive_seed

# Qwen2.5-VL's chat layout (system, user with images, assistant), for a tokenizer that ships without a template.
QWEN_CHAT_TEMPLATE = (
    "{% for message in messages %}<|im_start|>{{ message['role'] }}\n"
    "{% if message['content'] is string %}{{ message['content'] }}"
    "{% else %}{% for part in message['content'] %}"
    "{% if part['type'] == 'image' %}<|vision_start|><|image_pad|><|vision_end|>"
    "{% elif part['type'] == 'text' %}{{ part['text'] }}{% endif %}"
    "{% endfor %}{% endif %}<|im_end|>\n{% endfor %}"
    "{% if add_generation_prompt %}<|im_start|>assistant\n{% endif %}"
)
DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16, "float16": torch.float16}


class BadOption(ValueError):
    """A backend option that cannot be honoured here (no GPU, unknown dtype, no model folder); the core's registry
    reports it in one line naming the component."""


class ModelNotFound(BadOption, FileNotFoundError):
    """No model folder at the given path or cached repo id."""


class ContextOverflow(ValueError):
    """The prompt does not fit the model's context even with every droppable history image removed."""


def resolve_model_path(name: str | pathlib.Path) -> pathlib.Path:
    """A model folder: a local path, or a repo id already in the local Hugging Face cache (never downloaded)."""
    path = pathlib.Path(name)
    if not path.is_dir() and "/" in str(name) and not path.is_absolute():
        from huggingface_hub import snapshot_download

        try:
            path = pathlib.Path(snapshot_download(str(name), local_files_only=True))
        except Exception:  # not cached: report the name as given below
            path = pathlib.Path(name)
    if not (path / "config.json").exists():
        raise ModelNotFound(f"no model at {name} (expected a folder with config.json, or a cached repo id)")
    return path


def resolve_device(name: str) -> torch.device:
    """The torch device for a `device` option, refused with one line when it is not there (no GPU, say)."""
    try:
        device = torch.device(name)
    except RuntimeError:
        raise BadOption(f"device must be cpu, cuda or cuda:N, got {name!r}") from None
    if device.type == "cuda":
        if not torch.cuda.is_available():
            build = f"built for CUDA {torch.version.cuda}" if torch.version.cuda else "a CPU-only build"
            raise BadOption(f"device {name!r}: torch sees no CUDA GPU here (torch {torch.__version__}, {build}); "
                            "use device=cpu")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise BadOption(f"device {name!r}: only {torch.cuda.device_count()} CUDA GPU(s) here")
    elif device.type != "cpu":
        raise BadOption(f"device must be cpu, cuda or cuda:N, got {name!r}")
    return device


def load_processor(path: pathlib.Path):
    """The model's processor; without torchvision a Qwen-VL processor cannot build its video processor, so the
    tokenizer and image processor are assembled into a processor subclass that has none (SPEC §7)."""
    try:
        return AutoProcessor.from_pretrained(path)
    except (ImportError, AttributeError, ValueError, TypeError, OSError):
        tokenizer = AutoTokenizer.from_pretrained(path)
        image_processor = AutoImageProcessor.from_pretrained(path, backend="pil")
        cls = _without_video(_processor_class(path))
        template = pathlib.Path(path, "chat_template.jinja")
        chat_template = template.read_text() if template.exists() else tokenizer.chat_template
        return cls(image_processor=image_processor, tokenizer=tokenizer, video_processor=None,
                   chat_template=chat_template)


def _processor_class(path: pathlib.Path):
    config = json.loads(pathlib.Path(path, "config.json").read_text())
    names = {"qwen2_5_vl": "Qwen2_5_VLProcessor", "qwen2_vl": "Qwen2VLProcessor"}
    name = names.get(config.get("model_type"))
    if name is None:
        raise ValueError(f"cannot build a processor without torchvision for model type {config.get('model_type')!r}")
    return getattr(transformers, name)


def _without_video(cls):
    class ImageOnlyProcessor(cls):
        """The processor without a video processor: its class check would import torchvision."""

        def check_argument_for_proper_class(self, argument_name, argument):
            if argument_name == "video_processor" and argument is None:
                return None
            return super().check_argument_for_proper_class(argument_name, argument)

    ImageOnlyProcessor.__name__ = cls.__name__
    return ImageOnlyProcessor


def messages(prompt: Prompt) -> list[dict]:
    """Chat messages of a `Prompt`: each image after its label, then the prompt text."""
    content: list[dict] = []
    for i, image in enumerate(prompt.images):
        content.append({"type": "text", "text": f"Image {i + 1}: {image.label}.\n"})
        content.append({"type": "image"})
    content.append({"type": "text", "text": prompt.text})
    return [{"role": "system", "content": prompt.system}, {"role": "user", "content": content}]


class PerRowSampling(LogitsProcessor):
    """Temperature, top-p and the draw itself per row, each row from its own `torch.Generator`.

    A row's tokens depend only on its own seed and its own logits, never on which other rows share the `generate`
    call (batching, workers, resume). The returned scores keep only the drawn token, so `generate` runs greedy over
    them; a row at temperature 0 keeps its argmax."""

    def __init__(self, temperatures: torch.Tensor, top_p: float, generators: Sequence[torch.Generator]) -> None:
        if len(generators) != len(temperatures):
            raise ValueError("need one generator per row")
        self.temperatures = temperatures
        self.top_p = top_p
        self.generators = list(generators)

    def __call__(self, input_ids: torch.LongTensor, scores: torch.FloatTensor) -> torch.FloatTensor:
        scores = scores.float()
        greedy = self.temperatures <= 0
        scaled = scores / torch.where(greedy, torch.ones_like(self.temperatures), self.temperatures)[:, None]
        if self.top_p < 1.0:
            ordered, order = scaled.sort(dim=-1, descending=True)
            cumulative = ordered.softmax(-1).cumsum(-1)
            drop_sorted = cumulative - ordered.softmax(-1) > self.top_p  # keep the token that crosses top_p
            drop = torch.zeros_like(drop_sorted).scatter(-1, order, drop_sorted)
            scaled = scaled.masked_fill(drop, float("-inf"))
        cdf = scaled.softmax(-1).cumsum(-1)
        # inverse-CDF draw: one uniform per row from the row's own generator; side="right" never picks a 0-mass token
        u = torch.stack([torch.rand((), generator=g) for g in self.generators]).to(cdf.device)
        drawn = torch.searchsorted(cdf, (u[:, None] * cdf[:, -1:]).contiguous(), right=True)
        drawn = drawn.clamp(max=scores.shape[-1] - 1)
        choice = torch.where(greedy[:, None], scores.argmax(-1, keepdim=True), drawn)
        return torch.full_like(scores, float("-inf")).scatter(-1, choice, 0.0)


class ChoiceConstraint(LogitsProcessor):
    """Allows only continuations that spell one of the given token sequences (a small action vocabulary)."""

    def __init__(self, choices: Sequence[Sequence[int]], prompt_width: int) -> None:
        if not choices or any(not c for c in choices):
            raise ValueError("choices must be non-empty token sequences")
        self.choices = [tuple(c) for c in choices]
        self.prompt_width = prompt_width

    def __call__(self, input_ids: torch.LongTensor, scores: torch.FloatTensor) -> torch.FloatTensor:
        allowed = torch.zeros_like(scores, dtype=torch.bool)
        for row, generated in enumerate(input_ids[:, self.prompt_width:].tolist()):
            at = len(generated)
            for choice in self.choices:
                if len(choice) > at and list(choice[:at]) == generated:
                    allowed[row, choice[at]] = True
            if not allowed[row].any():  # finished: only the last token of the choice (end-of-turn) again
                allowed[row, self.choices[0][-1]] = True
        return scores.masked_fill(~allowed, float("-inf"))


@dataclass
class Encoded:
    """One prompt turned into model inputs: token ids (image tokens expanded) and its images' pixels."""

    ids: list[int]
    pixel_values: torch.Tensor | None
    image_grid_thw: torch.Tensor | None
    images_kept: int


class ChatModel:
    """A local image-text-to-text model (Qwen2.5-VL first) with batched generation of n samples per prompt."""

    def __init__(
        self,
        path: str | pathlib.Path,
        device: str = "cpu",
        dtype: str = "float32",
        max_context: int | None = None,
        max_images: int | None = None,
    ) -> None:
        if dtype not in DTYPES:
            raise BadOption(f"dtype must be one of {sorted(DTYPES)}, got {dtype!r}")
        self.device = resolve_device(device)
        self.path = resolve_model_path(path)
        self.model = AutoModelForImageTextToText.from_pretrained(self.path, dtype=DTYPES[dtype]).to(self.device)
        self.model.eval()
        self.processor = load_processor(self.path)
        self.tokenizer = self.processor.tokenizer
        if self.tokenizer.pad_token_id is None:
            self.tokenizer.pad_token = self.tokenizer.eos_token
        text_config = self.model.config.get_text_config()
        self.max_context = int(max_context or text_config.max_position_embeddings)
        self.max_images = max_images

    # ---- prompts → ids ----------------------------------------------------------------------------------------
    def encode(self, prompt: Prompt, reserve: int = 0) -> Encoded:
        """The prompt's ids, dropping the oldest history images (never the observation) until `reserve` more tokens
        fit in the context; `ContextOverflow` when even the kept images do not fit."""
        if self.max_images is not None:
            prompt = prompt.within(self.max_images)
        while True:
            encoded = self._encode_exactly(prompt)
            if len(encoded.ids) + reserve <= self.max_context:
                return encoded
            if not any(not image.keep for image in prompt.images):
                raise ContextOverflow(
                    f"prompt of {len(encoded.ids)} tokens + {reserve} to generate exceeds the context of "
                    f"{self.max_context} tokens with only the current observation's images left"
                )
            prompt = prompt.within(len(prompt.images) - 1)

    def _encode_exactly(self, prompt: Prompt) -> Encoded:
        text = self.processor.apply_chat_template(messages(prompt), add_generation_prompt=True, tokenize=False)
        images = [Image.fromarray(np.ascontiguousarray(image.pixels, dtype=np.uint8)) for image in prompt.images]
        inputs = self.processor(text=[text], images=images or None, return_tensors="pt")
        return Encoded(
            ids=inputs["input_ids"][0].tolist(),
            pixel_values=inputs.get("pixel_values"),
            image_grid_thw=inputs.get("image_grid_thw"),
            images_kept=len(images),
        )

    def reply_ids(self, reply: str, finished: bool = True) -> list[int]:
        """Token ids of a reply as the model would have written it (with its end-of-turn token when finished)."""
        ids = self.tokenizer(reply, add_special_tokens=False)["input_ids"]
        return ids + [self.tokenizer.eos_token_id] if finished else ids

    def collate(self, encoded: Sequence[Encoded], continuations: Sequence[Sequence[int]] | None = None) -> dict:
        """Left-padded batch of prompts, each followed by its continuation ids (for scoring and training)."""
        continuations = continuations or [[] for _ in encoded]
        rows = [list(e.ids) + list(c) for e, c in zip(encoded, continuations)]
        width = max(len(r) for r in rows)
        pad = self.tokenizer.pad_token_id
        input_ids = torch.full((len(rows), width), pad, dtype=torch.long)
        attention = torch.zeros((len(rows), width), dtype=torch.long)
        for i, row in enumerate(rows):
            input_ids[i, width - len(row):] = torch.tensor(row, dtype=torch.long)
            attention[i, width - len(row):] = 1
        batch = {"input_ids": input_ids.to(self.device), "attention_mask": attention.to(self.device)}
        pixels = [e.pixel_values for e in encoded if e.pixel_values is not None]
        if pixels:
            batch["pixel_values"] = torch.cat(pixels).to(self.device, self.model.dtype)
            batch["image_grid_thw"] = torch.cat([e.image_grid_thw for e in encoded if e.image_grid_thw is not None])
            batch["image_grid_thw"] = batch["image_grid_thw"].to(self.device)
        return batch

    # ---- generation -----------------------------------------------------------------------------------------------
    @torch.no_grad()
    def generate_ids(
        self,
        prompts: Sequence[Prompt],
        n: int,
        temperature: float | Sequence[float],
        top_p: float,
        max_new_tokens: int,
        seeds: Sequence[int | None] | None = None,
        encoded: Sequence[Encoded] | None = None,
        choices: Sequence[Sequence[int]] | None = None,
    ) -> list[list[list[int]]]:
        """n sampled continuations (token ids, without padding or end-of-turn) per prompt, all in one `generate`.

        `seeds` gives one seed per prompt: sample j of prompt i is drawn from `derive_seed(seeds[i], "sample", j)`
        alone, so the same prompt and seed give the same samples alone or inside any batch; a None seed (or no
        `seeds`) draws one from torch's global generator. `choices` (token-id sequences, each ending with
        end-of-turn) restricts every reply to one of them."""
        if not prompts:
            return []
        if n < 1:
            raise ValueError(f"n must be at least 1, got {n}")
        temperatures = [float(temperature)] * len(prompts) if np.isscalar(temperature) else list(temperature)
        if len(temperatures) != len(prompts) or any(t < 0 for t in temperatures):
            raise ValueError("need one non-negative temperature per prompt")
        seeds = list(seeds) if seeds is not None else [None] * len(prompts)
        if len(seeds) != len(prompts):
            raise ValueError(f"need one seed per prompt, got {len(seeds)} for {len(prompts)}")
        encoded = list(encoded) if encoded is not None else [self.encode(p, reserve=max_new_tokens) for p in prompts]
        sample = any(t > 0 for t in temperatures)
        copies = n if sample else 1  # greedy rows are identical: decode once, repeat
        batch = self.collate([e for e in encoded for _ in range(copies)])  # row i·copies + j: sample j of prompt i
        per_row = torch.tensor(temperatures, device=self.device).repeat_interleave(copies)
        processors: list[LogitsProcessor] = []
        if choices is not None:
            processors.append(ChoiceConstraint(choices, prompt_width=batch["input_ids"].shape[1]))
        if sample:
            generators = [_row_generator(seed, j) for seed in seeds for j in range(copies)]
            processors.append(PerRowSampling(per_row, float(top_p), generators))
        # sampling happens in PerRowSampling; `generate` itself only takes the argmax of what it leaves
        out = self.model.generate(
            **batch,
            do_sample=False,
            logits_processor=processors or None,
            max_new_tokens=max_new_tokens,
            pad_token_id=self.tokenizer.pad_token_id,
            eos_token_id=self.tokenizer.eos_token_id,
        )
        new = out[:, batch["input_ids"].shape[1]:].tolist()
        stops = {self.tokenizer.eos_token_id, self.tokenizer.pad_token_id}
        rows = [_until(row, stops) for row in new]
        return [[rows[i * copies + (j if sample else 0)] for j in range(n)] for i in range(len(prompts))]

    def generate(
        self,
        prompts: Sequence[Prompt],
        n: int,
        temperature: float | Sequence[float],
        top_p: float,
        max_new_tokens: int,
        seeds: Sequence[int | None] | None = None,
    ) -> list[list[Answer]]:
        """n sampled replies per prompt (batched across prompts, one seed per prompt); temperature 0 is greedy; a
        list of temperatures gives one per prompt. Each reply is an `Answer` with its token counts: its generated
        tokens (end-of-turn excluded) and, on a prompt's first reply, the prompt's tokens (image tokens included)."""
        encoded = [self.encode(p, reserve=max_new_tokens) for p in prompts]
        ids = self.generate_ids(prompts, n, temperature, top_p, max_new_tokens, seeds, encoded=encoded)
        return [
            [Answer(self.tokenizer.decode(row, skip_special_tokens=True),
                    Usage(tokens_in=len(e.ids) if j == 0 else 0, tokens_out=len(row))) for j, row in enumerate(rows)]
            for e, rows in zip(encoded, ids)
        ]

    def save(self, out: pathlib.Path) -> None:
        """Weights (safetensors) with the tokenizer, image processor and chat template: a folder `ChatModel` loads."""
        out = pathlib.Path(out)
        out.mkdir(parents=True, exist_ok=True)
        self.model.save_pretrained(out, safe_serialization=True)
        self.tokenizer.save_pretrained(out)
        self.processor.image_processor.save_pretrained(out)
        template = self.path / "chat_template.jinja"
        if template.exists() and template.resolve() != (out / "chat_template.jinja").resolve():
            (out / "chat_template.jinja").write_text(template.read_text())


def _until(row: list[int], stops: set[int]) -> list[int]:
    for i, token in enumerate(row):
        if token in stops:
            return row[:i]
    return row


def _row_generator(seed: int | None, sample: int) -> torch.Generator:
    """The CPU generator of one sampled row: from the prompt's seed and the sample index only."""
    if seed is None:
        seed = int(torch.randint(0, 2**62, ()).item())
    return torch.Generator().manual_seed(derive_seed(seed, "sample", sample))
