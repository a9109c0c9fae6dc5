"""The paper's agent rows on one env, in one invocation: MOCK policy-only, MOCK + oracle world model, MOCK + torch
world model (the paper-setup checkpoint, trained on PHYRE and I-PHYRE), MOCK + torch-all (the checkpoint trained on
all six envs) (PUCT search, the env's default strategy unless --strategy). Prints S.R.@1 and S.R.@K of each and the
ratios to MOCK policy-only, the baseline measured in the same run.

    python benchmarks/agent_comparison.py --env phyre --runs 3 [--tasks N] [--workers 2] [--out DIR [--resume]]

An --out that holds runs already is refused unless --resume is given (then each agent's run is continued, with its
configuration checked): the "same invocation" ratios must not mix runs silently.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from icprl_core.bench import BenchConfig, run_bench
from icprl_core.models import AgentConfig, SearchConfig
from icprl_core.report import merge_report

# --world-models names that are a world model with options: the torch backend's shipped checkpoints by name
WORLD_MODELS = {"torch-all": ("torch", {"model": "all"})}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", default="phyre")
    parser.add_argument("--split", default="test")
    parser.add_argument("--tasks", type=int, default=None)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--strategy", default="auto")
    parser.add_argument("--invalid-share", type=float, default=0.0, help="MOCK's share of unparseable answers")
    parser.add_argument("--world-models", default="oracle,torch,torch-all",
                        help=f"comma-separated world models or {', '.join(WORLD_MODELS)}")
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--budget", type=int, default=32)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--resume", action="store_true", help="continue the runs in --out")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="icprl-agents-"))
    if not args.resume and out.exists() and any(out.glob("*/config.json")):
        raise SystemExit(f"{out} holds runs already: pass --resume to continue them, or another --out")
    mock = {"invalid_share": args.invalid_share}
    agents = [("mock", AgentConfig(policy="mock", policy_options=mock))]
    for name in filter(None, args.world_models.split(",")):
        world_model, options = WORLD_MODELS.get(name, (name, {}))
        agents.append((f"mock+{name}", AgentConfig(
            policy="mock", policy_options=mock, world_model=world_model, world_model_options=options,
            strategy=args.strategy, search=SearchConfig(samples=args.samples, budget=args.budget))))
    rows, dirs = [], []
    for label, agent in agents:
        config = BenchConfig(envs=[args.env], split=args.split, tasks=args.tasks, runs=args.runs,
                             workers=args.workers, agent=agent)
        summary = run_bench(config, out / label, resume=args.resume)[args.env]
        k = max(int(x) for x in summary["success_rate_at"])
        rows.append((label, summary["success_rate_at"]["1"], summary["success_rate_at"][str(k)], k, summary))
        dirs.append(out / label)
    base1, basek = rows[0][1], rows[0][2]
    print(f"{args.env}, split {args.split}, {rows[0][4]['episodes']} episodes per agent ({args.runs} runs)")
    for label, sr1, srk, k, _ in rows:
        r1 = f"{sr1 / base1:.1f}x" if base1 else "n/a"
        rk = f"{srk / basek:.2f}x" if basek else "n/a"
        print(f"  {label:<16} S.R.@1 {100 * sr1:6.2f}% ({r1} MOCK)   S.R.@{k} {100 * srk:6.2f}% ({rk} MOCK)")
    table, plot = merge_report(dirs, out)
    print(f"table {table}, plot {plot}")


if __name__ == "__main__":
    main()
