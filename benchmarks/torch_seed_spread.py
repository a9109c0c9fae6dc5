"""How much of the torch agent's figure is its training seed: a torch world-model checkpoint's own recipe (its data,
held-out data and train-wm options, read from its config.json) retrained with other seeds, and the agents of
each model on the envs' test splits: the torch policy alone (`torch`) and, with `--agents torch,torch+torch`, the
torch policy + the same model as its world model (PUCT, each env's default strategy: agent_comparison.py's
`torch+torch-all` row). The checkpoint itself is the baseline, run in the same invocation.

    python benchmarks/torch_seed_spread.py --root DIR [--model all/recipe] [--seeds 1,2] [--envs kinetix,cutrope,iphyre,pooltool]
                                           [--agents torch[,torch+torch]] [--runs 3] [--workers 2] [--threads 2]
                                           [--out DIR]

--root holds the curated datasets under the relative paths the checkpoint names (`wm-train/<env>`, `wm-test/<env>`:
the folder its card's rebuild lines ran in). Printed: per agent, model (seed) and env S.R.@1 and S.R.@K, then each
agent and env's mean and standard deviation over the retrained seeds beside the checkpoint's figure. Training uses
--threads; the checkpoint's card names the thread count it was trained with. An --out of an earlier invocation keeps
its trained seeds: a seed whose model is there, trained on the same recipe, is not trained again (another --envs or
--agents then costs no training).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from icprl_core.bench import BenchConfig, run_bench
from icprl_core.metrics import last_attempt
from icprl_core.models import AgentConfig, SearchConfig
from icprl_models_torch import checkpoint
from icprl_models_torch.train import train_world_model

AGENTS = ("torch", "torch+torch")


def recipe(model: str) -> tuple[Path, dict, int]:
    """The checkpoint's folder, what train-wm was given (data paths and options, seed and threads left out) and its
    seed. A routed checkpoint has one recipe per network: one of them is named (`all/recipe`)."""
    path = checkpoint.resolve(model)
    meta = checkpoint.load(path)[1]
    if "routes" in meta:
        networks = ", ".join(meta["members"])
        raise ValueError(f"{model} is a routed checkpoint, a recipe per network ({networks}): name one of its "
                         f"networks, {model}/{meta['default']} say")
    options = {k: v for k, v in meta["options"].items() if k not in ("seed", "threads")}
    data = {"data": meta["data"], "more_data": meta["more_data"], "heldout_data": meta["heldout_data"]}
    return path, {**data, **options}, meta["seed"]


def agent(label: str, model: Path) -> AgentConfig:
    """`torch`: the torch policy ranking with `model`; `torch+torch`: that policy and `model` as the world model,
    with agent_comparison.py's search settings (its `torch+torch-all` row with --torch-all MODEL)."""
    policy = {"policy": "torch", "policy_options": {"model": str(model)}}
    if label == "torch":
        return AgentConfig(**policy)
    return AgentConfig(**policy, world_model="torch", world_model_options={"model": str(model)}, strategy="auto",
                       search=SearchConfig(samples=32, budget=32))


def trained(folder: Path, seed: int, data: Path, options: dict) -> bool:
    """Whether `folder` holds the recipe's model at `seed` already (an earlier invocation's)."""
    try:
        meta = checkpoint.load(folder)[1]
    except FileNotFoundError:
        return False
    recipe_options = {k: v for k, v in options.items() if k not in ("more_data", "heldout_data")}
    return (meta["data"] == str(data) and meta["more_data"] == options["more_data"]
            and meta["heldout_data"] == options["heldout_data"]
            and {k: v for k, v in meta["options"].items() if k != "threads"} == {**recipe_options, "seed": seed})


def figures_of(agent_config: AgentConfig, envs: list[str], args: argparse.Namespace,
               out: Path) -> dict[str, tuple[float, float, int]]:
    """S.R.@1, S.R.@K and K of one agent, per env."""
    figures = {}
    for env in envs:
        config = BenchConfig(envs=[env], split="test", runs=args.runs, workers=args.workers, agent=agent_config)
        summary = run_bench(config, out / env)[env]
        k = last_attempt(summary["success_rate_at"])
        figures[env] = (summary["success_rate_at"]["1"], summary["success_rate_at"][str(k)], k)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--root", type=Path, required=True)
    parser.add_argument("--model", default="all/recipe", help="a shipped checkpoint's name or a checkpoint folder")
    parser.add_argument("--seeds", default="1,2")
    parser.add_argument("--envs", default="kinetix,cutrope,iphyre,pooltool")
    parser.add_argument("--agents", default="torch", help=f"comma-separated, among {', '.join(AGENTS)}")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="icprl-seeds-"))
    envs = [e for e in args.envs.split(",") if e]
    labels = [a for a in args.agents.split(",") if a]
    unknown = [label for label in labels if label not in AGENTS]
    if unknown:  # refused before any training
        raise SystemExit(f"unknown agent {unknown[0]!r}: choose among {', '.join(AGENTS)}")
    try:
        path, options, _ = recipe(args.model)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    data = options.pop("data")
    root = args.root.resolve()
    options["more_data"] = [str(root / p) for p in options["more_data"]]
    options["heldout_data"] = ",".join(str(root / p) for p in options["heldout_data"].split(","))
    models = [("checkpoint", path)]
    for seed in (int(s) for s in args.seeds.split(",") if s):
        model = out / f"seed{seed}" / "model"
        if not trained(model, seed, root / data, options):
            train_world_model(root / data, model, seed=seed, threads=args.threads, **options)
        models.append((f"seed {seed}", model))
    print(f"test splits, {args.runs} runs; checkpoint {path}, and its recipe retrained from {root}")
    for name in labels:
        rows = [(label, figures_of(agent(name, model), envs, args, out / name / label.replace(" ", "_")))
                for label, model in models]
        print(f"{name}:")
        for label, figures in rows:
            cells = "   ".join(f"{env} {100 * a:5.2f}/{100 * b:5.2f}%@{k}" for env, (a, b, k) in figures.items())
            print(f"  {label:<10} {cells}", flush=True)
        for env in envs:
            last = [figures[env][1] for _, figures in rows[1:]]
            spread = f"{100 * statistics.mean(last):.2f} ± {100 * statistics.stdev(last):.2f}%" if len(last) > 1 else "n/a"
            print(f"  {env}: S.R. at the last attempt, checkpoint {100 * rows[0][1][env][1]:.2f}%, "
                  f"retrained seeds {spread}", flush=True)


if __name__ == "__main__":
    main()
