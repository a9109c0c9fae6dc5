"""Choose a torch recipe on a validation share of one env's train split, never on a test split: the first --tasks
train tasks of --env (the tasks `icprl curate --tasks N` and `icprl bench --split train --tasks N` take) are held
out, and a checkpoint's recipe (its data and train-wm options, read from its config.json as torch_seed_spread.py
does) and each --variant of it are trained on the rest of the data, then compared on the held-out tasks: the AUROC
of every model on every recipe's examples of those tasks, and agent_comparison.py's agents (torch policy, MOCK +
model, torch policy + model; MOCK alone once) run on those tasks by icprl's runner. The unchanged recipe is the
baseline, trained and run in the same invocation.

    python benchmarks/torch_validation_share.py --root DIR --env ENV --tasks N [--model all/recipe]
        [--variant 'NAME:KEY=VALUE[;KEY=VALUE...]' ...] [--agents mock,mock+torch-all,torch,torch+torch-all]
        [--runs 3] [--workers 2] [--invalid-share 0.0] [--threads 1] [--seeds S,S,...] [--env-option KEY=VALUE ...]
        [--out DIR]

A variant's KEY is a train-wm option (`image_size=96`; VALUE read as JSON where it parses), or `data.ENV` for a
dataset folder (relative to --root) that replaces the recipe's ENV dataset (`data.phyre=wm-sampled/phyre`: the same
tasks curated another way). --root holds the recipe's datasets under the relative paths its config names
(`wm-train/<env>`, the folder its card's rebuild lines ran in). The other envs' datasets are the recipe's, whole;
what trains sees of --env is its dataset less the held-out tasks (written under --out, images linked), and each
model's per-epoch held-out figures are on its own recipe's held-out examples (nothing is selected on them: the last
epoch is kept). An --out of an earlier invocation keeps what it trained and ran: a model trained on the same recipe
is not trained again, and the agents' runs are continued (`--resume`, configurations checked).

--env-option gives --env's options, for choosing the held-out tasks and for the agents' runs: `task_file=FILE`, a
task file in the env's own format whose train split is the validation set (tasks no recipe has, when they are a
larger generated split's last levels, say: the recipes' datasets then lose nothing).

--seeds trains each recipe at each seed (the checkpoint's own seed keeps the plain model name, `models/recipe`; the
others are `models/recipe-seedS`), compares every model's AUROC, and runs each agent that reads a model with each,
printing its mean over the seeds after them: the training seed alone moves the agents' rows by about as much as the
recipes the shares compared (the main README), so a difference within the seeds' spread is not one.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import tempfile
from pathlib import Path

import torch

from agent_comparison import agent, assignments, parse_label
from icprl_core.bench import BenchConfig, run_bench
from icprl_core.metrics import last_attempt
from icprl_core.plugins import registry
from icprl_core.report import rate_cell
from icprl_models_torch import checkpoint
from icprl_models_torch.train import Tensors, auroc_text, evaluate, load_datasets, train_world_model
from torch_seed_spread import recipe, trained

AGENTS = "mock,mock+torch-all,torch,torch+torch-all"


def parse_variant(text: str) -> tuple[str, dict[str, str], dict]:
    """`NAME:KEY=VALUE;...` -> (name, {env: dataset}, train-wm options)."""
    name, sep, body = text.partition(":")
    if not sep or not name or name == "recipe":
        raise ValueError(f"--variant {text!r}: expected NAME:KEY=VALUE[;KEY=VALUE...] (NAME not 'recipe')")
    options = assignments(body, f"--variant {text!r}")
    data = {key.removeprefix("data."): str(value) for key, value in options.items() if key.startswith("data.")}
    return name, data, {key: value for key, value in options.items() if not key.startswith("data.")}


def env_of(dataset: Path) -> str:
    """The one env a curated dataset holds (the recipe names one folder per env)."""
    if not (dataset / "manifest.json").is_file():
        raise SystemExit(f"{dataset}: not a curated dataset (no manifest.json; make it with icprl curate)")
    envs = json.loads((dataset / "manifest.json").read_text())["envs"]
    if len(envs) != 1:
        raise SystemExit(f"{dataset}: holds {', '.join(envs)}; a validation share needs one env per dataset")
    return envs[0]


def subset(source: Path, dest: Path, tasks: set[str], keep: bool) -> Path:
    """The examples of `source` whose task is in `tasks` (`keep`) or not: what curating only those tasks gives, since
    curation seeds each task by its id. The manifest says which tasks; the images are linked, not copied."""
    dest.mkdir(parents=True, exist_ok=True)
    manifest = json.loads((source / "manifest.json").read_text())
    manifest["subset"] = {"of": str(source), "tasks": "only" if keep else "without", "task_ids": sorted(tasks)}
    lines = [line for line in (source / "examples.jsonl").read_text().splitlines(keepends=True)
             if line.strip() and (json.loads(line)["task_id"] in tasks) == keep]
    done = [line for line in (source / "done.jsonl").read_text().splitlines(keepends=True)
            if line.strip() and (json.loads(line)["task_id"] in tasks) == keep]
    (dest / "examples.jsonl").write_text("".join(lines))
    (dest / "done.jsonl").write_text("".join(done))
    (dest / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    if not (dest / "images").exists():
        os.symlink((source / "images").resolve(), dest / "images")
    return dest


def examples_in(dataset: Path) -> int:
    return sum(1 for line in (dataset / "examples.jsonl").read_text().splitlines() if line.strip())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--env", required=True, help="the env whose first --tasks train tasks are held out")
    parser.add_argument("--tasks", type=int, required=True)
    parser.add_argument("--model", default="all/recipe",
                        help="the checkpoint whose recipe is varied: a name or a folder")
    parser.add_argument("--variant", action="append", default=[], help="NAME:KEY=VALUE[;KEY=VALUE...] (repeatable)")
    parser.add_argument("--agents", default=AGENTS, help="agent_comparison.py's labels, comma-separated ('' for none)")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--invalid-share", type=float, default=0.0, help="MOCK's share of unparseable answers")
    parser.add_argument("--strategy", default="auto")
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--budget", type=int, default=32)
    parser.add_argument("--threads", type=int, default=1, help="training threads (the shipped recipes: 1)")
    parser.add_argument("--seeds", default="", help="training seeds, comma-separated (default: the checkpoint's): "
                        "each recipe is trained and run at each, and the agents' means printed")
    parser.add_argument("--env-option", action="append", default=[], help="KEY=VALUE for --env (repeatable)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    if args.tasks < 1:
        parser.error("--tasks must be at least 1")
    try:
        variants = [("recipe", {}, {})] + [parse_variant(text) for text in args.variant]
    except ValueError as exc:
        parser.error(str(exc))
    if len({name for name, _, _ in variants}) < len(variants):
        parser.error("two --variant share a name")
    labels = [label for label in args.agents.split(",") if label]
    try:
        for label in labels:  # a wrong label is refused before any training
            parse_label(label)
    except ValueError as exc:
        parser.error(str(exc))
    out = (args.out or Path(tempfile.mkdtemp(prefix="icprl-validation-"))).resolve()
    root = args.root.resolve()
    try:
        path, options, seed = recipe(args.model)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()] or [seed]
    except ValueError:
        parser.error(f"--seeds {args.seeds!r}: expected integers, comma-separated")
    if len(set(seeds)) < len(seeds):
        parser.error(f"--seeds {args.seeds!r}: a seed given twice")
    datasets = [options.pop("data"), *options.pop("more_data")]
    options.pop("heldout_data")
    options.pop("holdout", None)  # the held-out tasks are given instead
    by_env = {env_of(root / p): p for p in datasets}
    if args.env not in by_env:
        parser.error(f"the recipe of {args.model} has no {args.env} dataset (it has {', '.join(by_env)})")
    for name, data, _ in variants:  # refused before any training
        unknown = sorted(set(data) - set(by_env))
        if unknown:
            parser.error(f"--variant {name}: the recipe has no {unknown[0]} dataset to replace")
        wrong = [(e, p) for e, p in data.items() if env_of(root / p) != e]
        if wrong:
            parser.error(f"--variant {name}: {root / wrong[0][1]} does not hold {wrong[0][0]}")
    try:
        env_options = assignments(";".join(args.env_option), "--env-option")
    except ValueError as exc:
        parser.error(str(exc))
    env = registry().make_environment(args.env, **env_options)
    held = set(env.task_ids("train")[: args.tasks])
    env.close()
    print(f"{args.env}: the first {len(held)} train tasks held out; recipe of {path}, datasets under {root}")

    models, val_sets = [], {}  # val_sets: per curation of --env, its held-out and fit subsets and who reads them
    for name, data, changes in variants:
        sources = {**by_env, **data}
        own = root / sources[args.env]
        key = str(own)
        if key not in val_sets:  # named by the curation, so an --out reused with other variants never mixes two
            tag = "data-" + re.sub(r"[^A-Za-z0-9._-]", "_", sources[args.env])
            val_sets[key] = (subset(own, out / tag / "held", held, keep=True),
                             subset(own, out / tag / "fit", held, keep=False), [])
        val, fit, owners = val_sets[key]
        owners.append(name)
        train_paths = [fit if e == args.env else root / p for e, p in sources.items()]
        recipe_options = {**options, **changes, "more_data": [str(p) for p in train_paths[1:]],
                          "heldout_data": str(val) if examples_in(val) else None}  # None: its data has none
        for s in seeds:  # the checkpoint's seed keeps the plain name: an --out of an earlier invocation still serves
            tag = name if s == seed else f"{name}-seed{s}"
            model = out / "models" / tag
            if not trained(model, s, train_paths[0], recipe_options):
                train_world_model(train_paths[0], model, seed=s, threads=args.threads, **recipe_options)
            models.append((name, s, tag, model))

    torch.set_num_threads(1)
    nets = [(name if s == seed else f"{name} s{s}", checkpoint.load(model)[0]) for name, s, _, model in models]
    print("AUROC on the held-out tasks' examples (rows: whose curation; columns: the model trained by each recipe)")
    print(f"  {'examples of':<24} {'n':>5} {'solving':>7}" + "".join(f" | {name:>12}" for name, _ in nets))
    for val, _, owners in val_sets.values():
        if not examples_in(val):
            print(f"  {','.join(owners):<24} {0:>5}: its data has none of the held-out tasks")
            continue
        sets = load_datasets([val])
        figures = [evaluate(net, Tensors(sets, net.config)) for _, net in nets]
        cells = "".join(f" | {auroc_text(f['auroc']):>12}" for f in figures)
        print(f"  {','.join(owners):<24} {figures[0]['examples']:>5} {figures[0]['positives']:>7}{cells}", flush=True)

    if not labels:
        return
    print(f"agents on the {len(held)} held-out train tasks, {args.runs} runs (S.R.@1 / S.R. at the last attempt, "
          "± the runs' standard deviation)")
    for label in labels:
        policy, _, world_model, _ = parse_label(label)
        reads_model = policy == "torch" or world_model == "torch-all"  # else the same agent for every recipe
        per_recipe: dict[str, list[tuple[float, float]]] = {}
        for name, s, tag, model in models if reads_model else models[:1]:
            args.torch_all = str(model)
            config = BenchConfig(envs=[args.env], split="train", tasks=args.tasks, runs=args.runs,
                                 workers=args.workers, env_options={args.env: env_options} if env_options else {},
                                 agent=agent(label, args))
            folder = out / "runs" / label / (tag if reads_model else "")
            summary = run_bench(config, folder, resume=(folder / "config.json").exists())[args.env]
            rates = summary["success_rate_at"]
            k = last_attempt(rates)
            per_recipe.setdefault(name, []).append((rates["1"], rates[str(k)]))
            which = (f" ({name})" if s == seed else f" ({name}, seed {s})") if reads_model else ""
            print(f"  {label + which:<32} {rate_cell(summary, 1):>15} / {rate_cell(summary, k):>15} @{k}", flush=True)
            if reads_model and len(seeds) > 1 and len(per_recipe[name]) == len(seeds):
                first, last = (100 * sum(r[i] for r in per_recipe[name]) / len(seeds) for i in (0, 1))
                which = f" ({name}, mean of {len(seeds)} seeds)"
                print(f"  {label + which:<32} {first:6.2f}% / {last:6.2f}% @{k}", flush=True)


if __name__ == "__main__":
    main()
