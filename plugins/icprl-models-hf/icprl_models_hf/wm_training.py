"""Training of the `hf` world model (`icprl train-wm --backend hf`): L_WM = BCE(p̂_succ, y) + λ_text · L_text.

Each curated example (format `icprl-wm-v1`, `icprl_core.curate`) becomes the env's WM prompt (initial and annotated
images, observation text, action) and the reply a trained model should write (`format_reply`: the annotation as the
prediction, p_succ 1.0 or 0.0). p̂_succ is `label_probability` at τ = 1 at the first character of the p_succ value,
teacher-forced on that reply: the very quantity `HFWorldModel` reports. L_text is the mean token cross-entropy of the
rest of the reply (the label character is BCE's alone). λ_text = 0.2 (paper).
"""

from __future__ import annotations

import json
import pathlib
import random
from typing import Any

import numpy as np
import torch
from PIL import Image

from icprl_core.curate import load_examples
from icprl_core.models import DecisionRequest, Observation, WorldModelQuery
from icprl_core.plugins import registry
from icprl_core.prompting import wm_prompt
from icprl_models_hf.chat import ChatModel
from icprl_models_hf.world_model import format_reply, label_probability, label_token_ids, parse_reply

LAMBDA_TEXT = 0.2


def wm_loss(p_hat: torch.Tensor, labels: torch.Tensor, text_nll: torch.Tensor, lambda_text: float = LAMBDA_TEXT):
    """L_WM = BCE(p̂_succ, y) + λ_text · L_text, each averaged over the batch; returns (loss, bce, text)."""
    bce = torch.nn.functional.binary_cross_entropy(p_hat.clamp(1e-6, 1 - 1e-6), labels.float())
    text = text_nll.mean()
    return bce + lambda_text * text, bce, text


def _image(data: pathlib.Path, relative: str) -> np.ndarray:
    return np.asarray(Image.open(data / relative).convert("RGB"))


def example_prompts(data: pathlib.Path) -> list[tuple[Any, Any, int]]:
    """(prompt, target reply, label) per curated example, prompts built from each env's own WM template."""
    envs: dict[str, Any] = {}
    protocols: dict[tuple[str, str], Any] = {}
    items = []
    for example in load_examples(data):
        key = (example.env, example.task_id)
        if key not in protocols:  # the protocol after the task's reset, as the runner reads it (Angry Birds fits it)
            if example.env not in envs:
                envs[example.env] = registry().make_environment(example.env)
            env = envs[example.env]
            env.reset(options={"task_id": example.task_id})
            protocols[key] = env.protocol
        observation = Observation(
            image=_image(data, example.initial), annotated=_image(data, example.annotated),
            text=example.observation_text,
        )
        request = DecisionRequest(env=example.env, task_id=example.task_id, protocol=protocols[key],
                                  observation=observation, attempt=1, seed=0)
        prompt = wm_prompt(WorldModelQuery(request=request, action_text=example.action_text))
        items.append((prompt, format_reply(example.annotation, example.label), int(example.label)))
    if not items:
        raise ValueError(f"{data}: the dataset has no examples")
    return items


def train_world_model(data: pathlib.Path, out: pathlib.Path, **options: Any) -> dict:
    """Fine-tune the model at `model=PATH` on the curated dataset and save it (safetensors) to `out`.

    Options: model (required), epochs 1, lr 1e-5, batch_size 4, lambda_text 0.2, seed 0, device cpu, dtype float32.
    Returns the figures: examples, steps, first and last loss, last BCE and text loss, last-epoch accuracy."""
    known = {"model", "epochs", "lr", "batch_size", "lambda_text", "seed", "device", "dtype"}
    unknown = set(options) - known
    if unknown:
        raise ValueError(f"unknown train-wm options for hf: {sorted(unknown)}; known: {sorted(known)}")
    if "model" not in options:
        raise ValueError("the hf trainer needs --option model=PATH (the base model to fine-tune)")
    epochs, lr = int(options.get("epochs", 1)), float(options.get("lr", 1e-5))
    batch_size, lambda_text = int(options.get("batch_size", 4)), float(options.get("lambda_text", LAMBDA_TEXT))
    seed = int(options.get("seed", 0))
    data, out = pathlib.Path(data), pathlib.Path(out)
    chat = ChatModel(options["model"], device=options.get("device", "cpu"), dtype=options.get("dtype", "float32"))
    success_id, failure_id = label_token_ids(chat.tokenizer)
    items = example_prompts(data)
    torch.manual_seed(seed)
    order = random.Random(seed)
    optimizer = torch.optim.AdamW(chat.model.parameters(), lr=lr)
    chat.model.train()
    history: list[dict[str, float]] = []
    for _ in range(epochs):
        indices = list(range(len(items)))
        order.shuffle(indices)
        correct = 0
        for at in range(0, len(indices), batch_size):
            batch = [items[i] for i in indices[at:at + batch_size]]
            loss, bce, text, p_hat = _step_loss(chat, batch, success_id, failure_id, lambda_text)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            labels = [label for _, _, label in batch]
            correct += sum(int((p > 0.5) == bool(y)) for p, y in zip(p_hat.tolist(), labels))
            history.append({"loss": loss.item(), "bce": bce.item(), "text": text.item()})
    chat.model.eval()
    chat.save(out)
    figures = {
        "examples": len(items),
        "steps": len(history),
        "loss_first": history[0]["loss"],
        "loss_last": history[-1]["loss"],
        "bce_last": history[-1]["bce"],
        "text_last": history[-1]["text"],
        "last_epoch_accuracy": correct / len(items),
        "lambda_text": lambda_text,
    }
    (out / "training.json").write_text(json.dumps({"figures": figures, "history": history}, indent=1))
    return figures


def _step_loss(chat: ChatModel, batch, success_id: int, failure_id: int, lambda_text: float):
    encoded, continuations, label_at = [], [], []
    for prompt, reply, _ in batch:
        value_at = parse_reply(reply).value_at
        head = chat.reply_ids(reply[:value_at], finished=False)
        encoded.append(chat.encode(prompt, reserve=len(head) + len(reply)))
        continuations.append(head + chat.reply_ids(reply[value_at:], finished=True))
        label_at.append(len(head))
    inputs = chat.collate(encoded, continuations)
    logits = chat.model(**inputs).logits.float()
    width = inputs["input_ids"].shape[1]
    label_logits, nll = [], []
    for row, (continuation, at) in enumerate(zip(continuations, label_at)):
        start = width - len(continuation)  # left padding: the continuation ends the row
        predicting = logits[row, start - 1:width - 1]  # logits at t predict the token at t + 1
        targets = inputs["input_ids"][row, start:width]
        token_nll = torch.nn.functional.cross_entropy(predicting, targets, reduction="none")
        keep = torch.ones_like(token_nll, dtype=torch.bool)
        keep[at] = False  # the label character is BCE's
        nll.append(token_nll[keep].mean())
        label_logits.append(predicting[at])
    p_hat = label_probability(torch.stack(label_logits), success_id, failure_id)
    labels = torch.tensor([label for _, _, label in batch], device=p_hat.device)
    loss, bce, text = wm_loss(p_hat, labels, torch.stack(nll), lambda_text)
    return loss, bce, text, p_hat.detach()
