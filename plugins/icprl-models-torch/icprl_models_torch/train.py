"""`icprl train-wm --backend torch`: train the world model on a curated dataset (icprl-wm-v1).

L_WM = BCE(p̂_succ, y) with p̂_succ the expectation over the p_succ bins (model.py). The paper adds λ_text·L_text for
its VLM's text prediction; this network has no text decoder, so that term does not apply here (the transformers
backend trains it). Held-out tasks (a second dataset given as `heldout_data=PATH`, else a share of the tasks) give accuracy
and AUROC; the weights go to safetensors with a model card.
"""

from __future__ import annotations

import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image
from torch.nn import functional as F

from icprl_core.curate import Example, load_examples
from icprl_models_torch import checkpoint
from icprl_models_torch.model import ModelConfig, WorldModelNet, encode_images, encode_text, expected_p
from icprl_models_torch.world_model import query_text


def auroc(scores: np.ndarray, labels: np.ndarray) -> float | None:
    """Area under the ROC curve (Mann–Whitney, ties counted half); None without both classes."""
    positives, negatives = scores[labels == 1], scores[labels == 0]
    if len(positives) == 0 or len(negatives) == 0:
        return None
    order = np.argsort(np.concatenate([positives, negatives]), kind="mergesort")
    values = np.concatenate([positives, negatives])[order]
    ranks = np.empty(len(values))
    i = 0
    while i < len(values):
        j = i
        while j + 1 < len(values) and values[j + 1] == values[i]:
            j += 1
        ranks[i : j + 1] = (i + j) / 2 + 1
        i = j + 1
    rank_of = np.empty(len(values))
    rank_of[order] = ranks
    return float((rank_of[: len(positives)].sum() - len(positives) * (len(positives) + 1) / 2)
                 / (len(positives) * len(negatives)))


class Tensors:
    """A dataset in memory: one image per task (its annotated initial state), action tokens and labels."""

    def __init__(self, data: Path, examples: list[Example], config: ModelConfig) -> None:
        tasks: dict[tuple[str, str], int] = {}
        images = []
        for e in examples:
            key = (e.env, e.task_id)
            if key not in tasks:
                tasks[key] = len(images)
                images.append(np.asarray(Image.open(Path(data) / e.annotated).convert("RGB")))
        self.images = encode_images(images, config.image_size) if images else torch.zeros(0, 3, 1, 1)
        self.image_index = torch.tensor([tasks[(e.env, e.task_id)] for e in examples], dtype=torch.long)
        self.texts = encode_text([query_text(e.env, e.action_text) for e in examples], config.text_length)
        self.labels = torch.tensor([float(e.label) for e in examples])
        self.envs = [e.env for e in examples]

    def __len__(self) -> int:
        return len(self.labels)


def split_by_task(examples: list[Example], share: float, rng: np.random.Generator) -> tuple[list[Example], list[Example]]:
    tasks = sorted({(e.env, e.task_id) for e in examples})
    held = {tasks[i] for i in rng.choice(len(tasks), max(1, int(round(share * len(tasks)))), replace=False)}
    return [e for e in examples if (e.env, e.task_id) not in held], [e for e in examples if (e.env, e.task_id) in held]


@torch.no_grad()
def evaluate(net: WorldModelNet, data: Tensors, batch: int = 256) -> dict[str, Any]:
    net.eval()
    p = []
    for i in range(0, len(data), batch):
        idx = slice(i, i + batch)
        p.append(expected_p(net(data.images[data.image_index[idx]], data.texts[idx])))
    scores = torch.cat(p).numpy() if p else np.zeros(0)
    labels = data.labels.numpy().astype(int)
    figures: dict[str, Any] = {"examples": int(len(labels)), "accuracy": float(((scores >= 0.5) == labels).mean()),
                               "auroc": auroc(scores, labels)}
    by_env = defaultdict(list)
    for i, env in enumerate(data.envs):
        by_env[env].append(i)
    figures["by_env"] = {
        env: {"examples": len(ix), "accuracy": float(((scores[ix] >= 0.5) == labels[ix]).mean()),
              "auroc": auroc(scores[ix], labels[ix])}
        for env, ix in sorted(by_env.items())
    }
    return figures


def train_world_model(
    data: Path,
    out: Path,
    epochs: int = 12,
    lr: float = 1e-3,
    batch_size: int = 64,
    seed: int = 0,
    heldout_data: str | None = None,
    holdout: float = 0.1,
    threads: int | None = None,
    **model_options: Any,
) -> dict[str, Any]:
    """Train, evaluate on held-out tasks, save safetensors + config + model card; returns the figures."""
    if threads:
        torch.set_num_threads(int(threads))
    torch.manual_seed(int(seed))
    rng = np.random.default_rng(int(seed))
    config = ModelConfig(**model_options)
    examples = load_examples(Path(data))
    if not examples:
        raise ValueError(f"{data}: the dataset has no examples")
    if heldout_data:
        train_examples, eval_examples = examples, load_examples(Path(heldout_data))
    else:
        train_examples, eval_examples = split_by_task(examples, float(holdout), rng)
    train = Tensors(Path(data), train_examples, config)
    held = Tensors(Path(heldout_data) if heldout_data else Path(data), eval_examples, config)
    net = WorldModelNet(config)
    optimizer = torch.optim.Adam(net.parameters(), lr=float(lr))
    history = []
    started = time.perf_counter()
    for epoch in range(int(epochs)):
        net.train()
        order = torch.from_numpy(rng.permutation(len(train)))
        total = 0.0
        for i in range(0, len(train), int(batch_size)):
            idx = order[i : i + int(batch_size)]
            p = expected_p(net(train.images[train.image_index[idx]], train.texts[idx])).clamp(1e-6, 1 - 1e-6)
            loss = F.binary_cross_entropy(p, train.labels[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
        figures = evaluate(net, held)
        history.append({"epoch": epoch + 1, "train_bce": total / len(train), "heldout_accuracy": figures["accuracy"],
                        "heldout_auroc": figures["auroc"]})
    result = {
        "train_examples": len(train),
        "heldout": evaluate(net, held),
        "epochs": history,
        "seconds": round(time.perf_counter() - started, 1),
    }
    meta = {"data": str(data), "heldout_data": heldout_data, "seed": int(seed), "epochs": int(epochs), "lr": float(lr),
            "batch_size": int(batch_size), "figures": result}
    checkpoint.save(net, Path(out), meta)
    (Path(out) / "model_card.md").write_text(model_card(meta))
    return result


def model_card(meta: dict[str, Any]) -> str:
    h = meta["figures"]["heldout"]
    lines = [
        "# ICPRL torch world model",
        "",
        "Reads the annotated observation (64×64) and `<env>: <canonical action text>`; outputs a distribution over",
        "p_succ bins 0.0..1.0 (expectation at temperature 0, a sampled bin above it).",
        "",
        f"- data: `{meta['data']}`"
        + (f", held-out set: `{meta['heldout_data']}`" if meta["heldout_data"] else ", held-out: a share of its tasks"),
        f"- training: {meta['epochs']} epochs, Adam lr {meta['lr']}, batch {meta['batch_size']}, seed {meta['seed']}",
        f"- training examples: {meta['figures']['train_examples']}",
        f"- held-out: {h['examples']} examples, accuracy {h['accuracy']:.3f}, AUROC "
        + (f"{h['auroc']:.3f}" if h["auroc"] is not None else "n/a"),
    ]
    for env, f in h["by_env"].items():
        auc = f"{f['auroc']:.3f}" if f["auroc"] is not None else "n/a"
        lines.append(f"  - {env}: {f['examples']} examples, accuracy {f['accuracy']:.3f}, AUROC {auc}")
    lines += ["", "Rebuild: see the README of icprl-models-torch.", ""]
    return "\n".join(lines) + "\n" + "```json\n" + json.dumps(meta["figures"]["epochs"], indent=1) + "\n```\n"
