"""Turn-Aware GRPO learns on CPU: the tiny random Qwen2.5-VL on one fixed task of the `toss` test env.

A random model never writes a valid action, so sampling is constrained to the codec's 25 enumerated actions (two of
which solve task toss-00) and the learning rate is large; the rollouts, advantages and loss are the real ones
(`icprl_models_hf.train_policy`). Prints the mean reward, KL and clip fraction per step, and the mean reward of the
first and last quarter of the steps (the baseline is the untrained model's first steps, measured in the same run).
With `--updates 2` each group serves two gradient steps, so the second sees π_θ ≠ π_old and the ratio clip acts.

    nice -n 15 python benchmarks/hf_grpo_toss.py --steps 40 --lr 2e-3 --updates 2
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def ensure_toss() -> None:
    """Register the throwaway `toss` env from the core's tests when it is not installed."""
    from icprl_core.plugins import registry

    reg = registry()
    if "toss" not in reg.names("environments"):
        sys.path.insert(0, str(ROOT / "tests" / "plugins" / "icprl-testenv"))
        import icprl_testenv.plugin as toss_plugin

        reg.register_plugin(toss_plugin, "testenv", "icprl-testenv")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--group", type=int, default=8)
    parser.add_argument("--attempts", type=int, default=1)
    parser.add_argument("--updates", type=int, default=1, help="gradient steps per group (μ)")
    args = parser.parse_args()
    ensure_toss()
    from icprl_models_hf.tiny import save_tiny_qwen
    from icprl_models_hf.train_policy import GRPOConfig, train_policy

    with tempfile.TemporaryDirectory() as tmp:
        model = save_tiny_qwen(pathlib.Path(tmp) / "tiny", seed=0)
        config = GRPOConfig(envs=["toss"], model=str(model), tasks=1, steps=args.steps, group=args.group, lr=args.lr,
                            attempts=args.attempts, updates=args.updates, constrain_to_actions=True, temperature=1.0,
                            top_p=1.0, max_new_tokens=24, save_every=args.steps)
        started = time.perf_counter()
        figures = train_policy(config, pathlib.Path(tmp) / "ckpt", on_step=lambda r: print(
            f"step {r['step']:>3}: reward {r['reward']:.3f} "
            + (f"kl {r['kl']:.5f} clip {r['clip_fraction']:.3f} loss {r['loss']:.4f}" if r["updated"]
               else "no spread, no update")
            + f"  ({time.perf_counter() - started:.0f} s)", flush=True))
    rewards = figures["rewards"]
    quarter = max(1, len(rewards) // 4)
    first, last = sum(rewards[:quarter]) / quarter, sum(rewards[-quarter:]) / quarter
    print(f"mean reward, first {quarter} steps (baseline): {first:.3f}; last {quarter} steps: {last:.3f}")


if __name__ == "__main__":
    main()
