"""Torch world models on held-out curated examples: accuracy and AUROC per env, beside the baselines of the same
examples measured in the same run.

Workload: curated `icprl-wm-v1` datasets of tasks the models were not trained on, one or several (`--data` repeated;
for the shipped `all` checkpoint, each env's test split as its model card's curate lines build them; for the
paper-setup `phyre-iphyre` one, PHYRE's within-template test tasks, `icprl curate --env phyre --split within-test
--cap 6 --out wm-heldout`). Baselines, from the same examples: accuracy of always answering the majority label (what a
constant predictor scores; 0.5 only when the labels are balanced) and the AUROC of a constant score (0.5, ties
counted half). Several `--model`s (shipped names or folders) are measured on the same examples, side by side.

    python benchmarks/torch_wm_heldout.py --data wm-test/phyre [--data wm-test/iphyre ...] [--model all --model phyre-iphyre]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from icprl_models_torch import checkpoint
from icprl_models_torch.train import Tensors, auroc_text, evaluate, load_datasets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, action="append", required=True,
                        help="a curated dataset held out from training (repeatable)")
    parser.add_argument("--model", action="append", default=None,
                        help="a shipped checkpoint's name or a checkpoint folder (repeatable; default: the default one)")
    args = parser.parse_args()
    try:
        datasets = load_datasets(args.data)
        models = [(name, *checkpoint.load(checkpoint.resolve(name))) for name in (args.model or [None])]
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    torch.set_num_threads(1)
    figures = [evaluate(net, Tensors(datasets, net.config)) for _, net, _ in models]
    names = [name or checkpoint.DEFAULT for name, _, _ in models]
    base = figures[0]
    print(f"held out: {', '.join(map(str, args.data))}: {base['examples']} examples, {base['positives']} solving")
    header = "".join(f" | {n + ' AUROC':>18} {'acc':>5}" for n in names)
    print(f"  {'env':<11} {'examples':>8} {'solving':>7}{header} | const AUROC | majority acc")
    rows = [(env, [f["by_env"][env] for f in figures]) for env in base["by_env"]] + [("all", figures)]
    for env, per_model in rows:
        first = per_model[0]
        cells = "".join(f" | {auroc_text(f['auroc']):>18} {f['accuracy']:.3f}" for f in per_model)
        print(f"  {env:<11} {first['examples']:>8} {first['positives']:>7}{cells} | "
              f"{auroc_text(first['constant_auroc']):>11} | {first['majority_accuracy']:.3f}")


if __name__ == "__main__":
    main()
