"""`icprl train-wm --backend torch`: train the world model on a curated dataset (icprl-wm-v1).

L_WM = BCE(p̂_succ, y) with p̂_succ the expectation over the p_succ bins (model.py). The paper adds λ_text·L_text for
its VLM's text prediction; this network has no text decoder, so that term does not apply here (the transformers
backend trains it). `members=M` trains M networks alike, member m from seed + m (member m is the network
`seed=seed+m` would train, with held-out data given), saved as one ensemble whose card gives each member's held-out
figures beside the ensemble's. Several datasets train one model: `--data` and `more_data=PATH,PATH,...` (one per env,
say); a task found in two of them is refused, so no task counts twice. Held-out tasks (`heldout_data=PATH[,PATH...]`,
which must share no task with the training data, else a share of the tasks) give accuracy and AUROC per env; the
weights go to safetensors with a model card that says how to rebuild them.
"""

from __future__ import annotations

import json
import shlex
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
from icprl_models_torch.model import (Ensemble, ModelConfig, Routed, WorldModelNet, by_network, encode_images,
                                      encode_text, expected_p)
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


Dataset = tuple[Path, list[Example]]  # a curated dataset's folder (its image paths are relative to it) and examples


def dataset_paths(value: str | Path | list | tuple | None) -> list[Path]:
    """Paths from a list or from a comma-separated text (what `--option more_data=A,B` gives)."""
    if value is None:
        return []
    items = value if isinstance(value, (list, tuple)) else str(value).split(",")
    return [Path(str(item).strip()) for item in items if str(item).strip()]


def load_datasets(paths: list[Path]) -> list[Dataset]:
    """Each dataset's examples; a missing or foreign folder, or one task in two datasets, is one line."""
    datasets: list[Dataset] = []
    owner: dict[tuple[str, str], Path] = {}
    for path in paths:
        if not (path / "manifest.json").is_file():
            raise ValueError(f"{path}: not a curated dataset (no manifest.json; make it with icprl curate)")
        examples = load_examples(path)
        for key in dict.fromkeys((e.env, e.task_id) for e in examples):
            if key in owner:
                raise ValueError(f"task {key[0]} {key[1]} is in both {owner[key]} and {path}: give each task once")
            owner[key] = path
        datasets.append((path, examples))
    return datasets


class Tensors:
    """Datasets in memory: one image per decision state (annotated), action tokens and labels."""

    def __init__(self, datasets: list[Dataset], config: ModelConfig) -> None:
        states: dict[Path, int] = {}
        images = []
        index = []
        for root, part in datasets:
            for e in part:
                path = Path(root) / e.annotated
                if path not in states:
                    states[path] = len(images)
                    images.append(np.asarray(Image.open(path).convert("RGB")))
                index.append(states[path])
        examples = [e for _, part in datasets for e in part]
        self.images = encode_images(images, config.image_size) if images else torch.zeros(0, 3, 1, 1)
        self.image_index = torch.tensor(index, dtype=torch.long)
        self.texts = encode_text([query_text(e.env, e.action_text, config.action_decimals) for e in examples],
                                 config.text_length)
        self.states = (encode_text([e.observation_text for e in examples], config.state_length)
                       if config.state_length else None)
        self.labels = torch.tensor([float(e.label) for e in examples])
        self.envs = [e.env for e in examples]

    def __len__(self) -> int:
        return len(self.labels)

    def logits(self, net: WorldModelNet | Ensemble, idx: torch.Tensor | slice) -> torch.Tensor:
        states = self.states[idx] if self.states is not None else None
        return net(self.images[self.image_index[idx]], self.texts[idx], states)


def split_by_task(datasets: list[Dataset], share: float, rng: np.random.Generator) -> tuple[list[Dataset], list[Dataset]]:
    """Hold out a share of the tasks (drawn over all datasets together)."""
    tasks = sorted({(e.env, e.task_id) for _, part in datasets for e in part})
    held = {tasks[i] for i in rng.choice(len(tasks), max(1, int(round(share * len(tasks)))), replace=False)}
    return ([(root, [e for e in part if (e.env, e.task_id) not in held]) for root, part in datasets],
            [(root, [e for e in part if (e.env, e.task_id) in held]) for root, part in datasets])


def _rates(scores: np.ndarray, labels: np.ndarray) -> dict[str, Any]:
    """The model's accuracy and AUROC beside the baselines of the same examples: always the majority label, and a
    constant score (AUROC 0.5 by ties)."""
    positives = int(labels.sum())
    return {"examples": int(len(labels)), "positives": positives,
            "accuracy": float(((scores >= 0.5) == labels).mean()), "auroc": auroc(scores, labels),
            "majority_accuracy": max(positives, len(labels) - positives) / len(labels),
            "constant_auroc": auroc(np.full(len(labels), 0.5), labels)}


@torch.no_grad()
def evaluate(net: WorldModelNet | Ensemble | Routed, data: Tensors, batch: int = 256) -> dict[str, Any]:
    """Accuracy and AUROC, overall and per env; each example scored by the network that serves its env."""
    net.eval()
    scores = np.zeros(len(data), dtype=np.float32)
    for network, ix in by_network(net, data.envs):
        for i in range(0, len(ix), batch):
            part = torch.tensor(ix[i : i + batch])
            scores[part.numpy()] = expected_p(data.logits(network, part)).numpy()
    labels = data.labels.numpy().astype(int)
    figures = _rates(scores, labels)
    by_env = defaultdict(list)
    for i, env in enumerate(data.envs):
        by_env[env].append(i)
    figures["by_env"] = {env: _rates(scores[ix], labels[ix]) for env, ix in sorted(by_env.items())}
    return figures


def train_world_model(
    data: Path,
    out: Path,
    epochs: int = 12,
    lr: float = 1e-3,
    batch_size: int = 64,
    seed: int = 0,
    more_data: str | list | None = None,
    heldout_data: str | list | None = None,
    holdout: float = 0.1,
    threads: int | None = None,
    env_balance: float = 0.0,
    **model_options: Any,
) -> dict[str, Any]:
    """Train on `data` and `more_data`, evaluate on held-out tasks, save safetensors + config + model card; returns
    the figures. `env_balance` b weighs each example by n_env^-b (mean weight 1): 0 counts every example alike, 1
    gives every env the same total weight, whatever its number of examples."""
    if threads:
        torch.set_num_threads(int(threads))
    torch.manual_seed(int(seed))
    rng = np.random.default_rng(int(seed))
    config = ModelConfig(**model_options)
    train_paths, heldout_paths = [Path(data), *dataset_paths(more_data)], dataset_paths(heldout_data)
    datasets = load_datasets(train_paths)
    if not any(part for _, part in datasets):
        raise ValueError(f"{', '.join(map(str, train_paths))}: the training data has no examples")
    if heldout_paths:
        held_sets = load_datasets(heldout_paths)
        trained = {(e.env, e.task_id) for _, part in datasets for e in part}
        seen = sorted({(e.env, e.task_id) for _, part in held_sets for e in part} & trained)
        if seen:
            raise ValueError(f"{len(seen)} held-out tasks are in the training data too (first: {' '.join(seen[0])}): "
                             "held-out figures need tasks not trained on")
    else:
        datasets, held_sets = split_by_task(datasets, float(holdout), rng)
    train = Tensors(datasets, config)
    held = Tensors(held_sets, config)
    weights = env_weights(train.envs, float(env_balance))
    nets, history = [], []
    started = time.perf_counter()
    for member in range(config.members):
        if member:
            torch.manual_seed(int(seed) + member)
            rng = np.random.default_rng(int(seed) + member)
        nets.append(WorldModelNet(config))
        for row in fit(nets[-1], train, held, weights, int(epochs), float(lr), int(batch_size), rng):
            history.append({"member": member, **row} if config.members > 1 else row)
    net = Ensemble(config, nets) if config.members > 1 else nets[0]
    result = {
        "train_examples": len(train),
        "train_by_env": {env: train.envs.count(env) for env in sorted(set(train.envs))},
        "heldout": evaluate(net, held),
        **({"members_heldout": [evaluate(member, held) for member in nets]} if config.members > 1 else {}),
        "epochs": history,
        "seconds": round(time.perf_counter() - started, 1),
    }
    options = {"epochs": int(epochs), "lr": float(lr), "batch_size": int(batch_size), "seed": int(seed),
               **({"threads": int(threads)} if threads else {}),
               **({"env_balance": float(env_balance)} if env_balance else {}), **model_options}
    if not heldout_paths:
        options["holdout"] = float(holdout)
    meta = {"data": str(data), "more_data": [str(p) for p in train_paths[1:]],
            "heldout_data": ",".join(map(str, heldout_paths)) or None, "seed": int(seed), "epochs": int(epochs),
            "lr": float(lr), "batch_size": int(batch_size), "options": options,
            "curation": {str(path): _manifest(path) for path in train_paths + heldout_paths},
            "out": str(out), "figures": result}
    checkpoint.save(net, Path(out), meta)
    (Path(out) / "model_card.md").write_text(model_card(meta))
    return result


def fit(net: WorldModelNet, train: Tensors, held: Tensors, weights: torch.Tensor, epochs: int, lr: float,
        batch_size: int, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Adam on the weighted BCE of p̂, batches in `rng`'s order; each epoch's train BCE and held-out figures."""
    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    history = []
    for epoch in range(epochs):
        net.train()
        order = torch.from_numpy(rng.permutation(len(train)))
        total = 0.0
        for i in range(0, len(train), batch_size):
            idx = order[i : i + batch_size]
            p = expected_p(train.logits(net, idx)).clamp(1e-6, 1 - 1e-6)
            loss = (F.binary_cross_entropy(p, train.labels[idx], reduction="none") * weights[idx]).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
        figures = evaluate(net, held)
        history.append({"epoch": epoch + 1, "train_bce": total / len(train), "heldout_accuracy": figures["accuracy"],
                        "heldout_auroc": figures["auroc"]})
    return history


def env_weights(envs: list[str], balance: float) -> torch.Tensor:
    """n_env^-balance per example, scaled to mean 1."""
    counts = {env: envs.count(env) for env in set(envs)}
    weights = torch.tensor([counts[env] ** -balance for env in envs], dtype=torch.float32)
    return weights * len(weights) / weights.sum() if len(weights) else weights


def _manifest(path: Path) -> dict[str, Any]:
    return json.loads((path / "manifest.json").read_text())


def curate_command(out: str, manifest: dict[str, Any]) -> str:
    """The `icprl curate` line that rebuilds a dataset from its manifest (workers change no example)."""
    parts = ["icprl curate", *(f"--env {env}" for env in manifest.get("envs", [])),
             f"--split {manifest.get('split', 'train')}"]
    if manifest.get("tasks"):
        parts.append(f"--tasks {manifest['tasks']}")
    parts += [f"--cap {manifest.get('cap', 16)}"]
    if manifest.get("solving", "recorded") != "recorded":
        parts.append(f"--solving {manifest['solving']}")
    if manifest.get("samples"):
        parts.append(f"--samples {manifest['samples']}")
    if manifest.get("states", "initial") != "initial":
        parts.append(f"--states {manifest['states']}")
    parts.append(f"--seed {manifest.get('seed', 0)}")
    if manifest.get("annotator", "template") != "template":
        parts.append(f"--annotator {manifest['annotator']}")
    if manifest.get("frames") is False:
        parts.append("--no-frames")
    for env, options in sorted(manifest.get("env_options", {}).items()):
        parts += [f"--env-option {env}:{key}={value}" for key, value in sorted(options.items())]
    return " ".join([*parts, f"--out {out}"])


def train_command(meta: dict[str, Any]) -> str:
    parts = [f"icprl train-wm --backend torch --data {meta['data']} --out {meta['out']}"]
    if meta.get("more_data"):
        parts.append(f"--option more_data={','.join(meta['more_data'])}")
    if meta.get("heldout_data"):
        parts.append(f"--option heldout_data={meta['heldout_data']}")
    parts += ["--option " + shlex.quote(f"{key}={value if isinstance(value, str) else json.dumps(value)}")
              for key, value in meta.get("options", {}).items()]
    return " ".join(parts)


def auroc_text(value: float | None) -> str:
    """An AUROC as the cards and benchmarks print it; n/a where one label is missing."""
    return f"{value:.3f}" if value is not None else "n/a"


def model_card(meta: dict[str, Any]) -> str:
    figures, options = meta["figures"], meta.get("options", {})
    h, parts = figures["heldout"], figures.get("members_heldout", [])
    held = f"held-out set: `{meta['heldout_data']}`" if meta["heldout_data"] else "held-out: a share of its tasks"
    data = ", ".join(f"`{p}`" for p in [meta["data"], *meta.get("more_data", [])])
    seeds = (f"seeds {meta['seed']}..{meta['seed'] + len(parts) - 1}, one per member of an ensemble of {len(parts)} "
             "(p_succ bins: the members' mean distribution)" if parts else f"seed {meta['seed']}")
    each = f" (members: {' / '.join(auroc_text(f['auroc']) for f in parts)})" if parts else ""
    lines = [
        "# ICPRL torch world model",
        "",
        "Reads the annotated observation (64×64) and `<env>: <canonical action text>`"
        + (f", and the observation's text state (its first {options['state_length']} bytes)"
           if options.get("state_length") else "")
        + "; outputs a distribution over",
        "p_succ bins 0.0..1.0 (expectation at temperature 0, a sampled bin above it)."
        + (f" The numbers of an env's action text are rounded to {json.dumps(options['action_decimals'])} decimal "
           "places before it is read." if options.get("action_decimals") else ""),
        "",
        f"- data: {data}, {held}",
        f"- training: {meta['epochs']} epochs, Adam lr {meta['lr']}, batch {meta['batch_size']}, {seeds}, "
        f"{figures.get('seconds', 'n/a')} s",
        f"- training examples: {figures['train_examples']}"
        + (" (" + ", ".join(f"{env} {n}" for env, n in figures["train_by_env"].items()) + ")"
           if figures.get("train_by_env") else ""),
        f"- held-out: {h['examples']} examples, accuracy {h['accuracy']:.3f}, AUROC {auroc_text(h['auroc'])}{each}",
        "",
        "| env (held out) | examples | solving | AUROC |" + (" members' AUROC |" if parts else "")
        + " accuracy | baseline: constant score AUROC | baseline: majority label accuracy |",
        "|---|---|---|---|" + ("---|" if parts else "") + "---|---|---|",
    ]
    for env, f in h["by_env"].items():
        members = (" / ".join(auroc_text(part["by_env"][env]["auroc"]) for part in parts) + " | ") if parts else ""
        lines.append(f"| {env} | {f['examples']} | {f.get('positives', 'n/a')} | {auroc_text(f['auroc'])} | {members}"
                     f"{f['accuracy']:.3f} | {auroc_text(f.get('constant_auroc'))} | "
                     + (f"{f['majority_accuracy']:.3f} |" if "majority_accuracy" in f else "n/a |"))
    if meta.get("curation"):
        lines += ["", "Rebuild (from the repository root; `--workers N` may be added to each curate line, it changes "
                  "no example):", "", "```bash"]
        lines += [curate_command(path, manifest) for path, manifest in meta["curation"].items()]
        lines += [train_command(meta), "```"]
    else:
        lines += ["", "Rebuild: see the README of icprl-models-torch."]
    lines.append("")
    return "\n".join(lines) + "\n" + "```json\n" + json.dumps(figures["epochs"], indent=1) + "\n```\n"
