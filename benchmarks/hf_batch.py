"""Episodes per second of the `hf` policy (tiny random Qwen2.5-VL, CPU) with batch size 1 and 8, and their ratio.

Both runs play the same episodes (first N tasks of the split, one attempt each, policy only) through the real bench;
batch size is how many episodes share one `generate`. Each request samples from its own seed, so both runs write the
same answers (checked): the same work, batched or not.

    nice -n 15 python benchmarks/hf_batch.py --env iphyre --tasks 8
"""

from __future__ import annotations

import argparse
import json
import pathlib
import tempfile
import time

from icprl_core.bench import BenchConfig, run_bench
from icprl_core.models import AgentConfig
from icprl_models_hf.tiny import save_tiny_qwen


def episodes_per_second(env: str, tasks: int, batch_size: int, model: pathlib.Path, out: pathlib.Path,
                        max_new_tokens: int) -> float:
    config = BenchConfig(
        envs=[env], tasks=tasks, attempts=1, batch_size=batch_size,
        agent=AgentConfig(policy="hf", policy_options={"model": str(model), "max_new_tokens": max_new_tokens}),
    )
    started = time.perf_counter()
    summary = run_bench(config, out)
    elapsed = time.perf_counter() - started
    return summary[env]["episodes"] / elapsed


def answers(out: pathlib.Path) -> list[tuple[str, list[str]]]:
    """Each episode's task and action texts, in task order."""
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    return sorted((r["task_id"], [a["action_text"] for a in r["attempts"]]) for r in records)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", default="iphyre")
    parser.add_argument("--tasks", type=int, default=8)
    parser.add_argument("--max-new-tokens", type=int, default=32)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        model = save_tiny_qwen(pathlib.Path(tmp) / "tiny")
        # warm-up: model load and first-call costs stay out of both figures
        episodes_per_second(args.env, 1, 1, model, pathlib.Path(tmp) / "warm", args.max_new_tokens)
        one = episodes_per_second(args.env, args.tasks, 1, model, pathlib.Path(tmp) / "b1", args.max_new_tokens)
        eight = episodes_per_second(args.env, args.tasks, 8, model, pathlib.Path(tmp) / "b8", args.max_new_tokens)
        same = answers(pathlib.Path(tmp) / "b1") == answers(pathlib.Path(tmp) / "b8")
    print(f"{args.env}, {args.tasks} episodes, tiny Qwen2.5-VL on CPU, {args.max_new_tokens} new tokens per answer")
    print(f"batch size 1 (baseline): {one:.3f} episodes/s")
    print(f"batch size 8:            {eight:.3f} episodes/s")
    print(f"ratio: {eight / one:.2f}x")
    print(f"same answers with batch size 1 and 8: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
