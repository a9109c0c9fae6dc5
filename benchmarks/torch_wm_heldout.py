"""The torch world model on held-out curated examples: accuracy and AUROC, beside the baselines of the same examples.

Workload: a curated `icprl-wm-v1` dataset the model was not trained on (for the shipped checkpoint: PHYRE's
within-template test tasks, `icprl curate --env phyre --split within-test --cap 6 --workers 2 --out wm-heldout`, as
plugins/icprl-models-torch/README.md builds it). Baselines, from the same examples: accuracy of always answering the
majority label (what a constant predictor scores; 0.5 only when the labels are balanced) and AUROC 0.5 (any
constant or random score).

    python benchmarks/torch_wm_heldout.py --data wm-heldout [--model CHECKPOINT_DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from icprl_core.curate import load_examples
from icprl_models_torch import checkpoint
from icprl_models_torch.train import Tensors, evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a curated dataset held out from training")
    parser.add_argument("--model", type=Path, default=None, help="checkpoint folder (default: the shipped one)")
    args = parser.parse_args()
    if not (args.data / "manifest.json").exists():
        parser.error(f"{args.data} is not a curated dataset (no manifest.json): make it with icprl curate")
    torch.set_num_threads(1)
    folder = args.model or checkpoint.shipped()
    net, _ = checkpoint.load(folder)
    examples = load_examples(args.data)
    figures = evaluate(net, Tensors(args.data, examples, net.config))
    positives = sum(1 for e in examples if e.label)
    majority = max(positives, len(examples) - positives) / len(examples)
    auroc = f"{figures['auroc']:.3f}" if figures["auroc"] is not None else "n/a"
    print(f"{folder.name} on {args.data}: {figures['examples']} examples, {positives} solving "
          f"({100 * positives / len(examples):.1f}%)")
    print(f"  model:    accuracy {figures['accuracy']:.3f}, AUROC {auroc}")
    print(f"  baseline: accuracy {majority:.3f} (always the majority label), AUROC 0.500 (a constant score)")
    for env, row in figures["by_env"].items():
        env_auroc = f"{row['auroc']:.3f}" if row["auroc"] is not None else "n/a"
        print(f"  {env}: {row['examples']} examples, accuracy {row['accuracy']:.3f}, AUROC {env_auroc}")


if __name__ == "__main__":
    main()
