"""The paper's agent rows on one env, in one invocation, each `POLICY[+WORLD_MODEL]` of --agents (default: all six):
MOCK policy-only; MOCK + the oracle world model; MOCK + torch (the paper-setup checkpoint, trained on PHYRE and
I-PHYRE); MOCK + torch-all (the checkpoint trained on all six envs); the torch policy alone (the env's actions ranked
by the torch-all network, no MOCK candidates); torch policy + torch-all, the project's own agent. An agent with a
world model runs the PUCT search (the env's default strategy unless --strategy). Prints S.R.@1 and S.R.@K of each,
its wall time in this invocation, the ratios to MOCK policy-only and each agent's share of the MOCK to MOCK + oracle
gap where --agents ran those (the baselines measured in the same run; none printed without them), and the paper's
GPT-o3 (#11) and best ICPRL (#36) rows for the env.

    python benchmarks/agent_comparison.py --env phyre --runs 3 [--tasks N] [--workers 2] [--torch-all CHECKPOINT]
                                          [--out DIR [--resume]]

--torch-all names the checkpoint that torch-all and the torch policy read: a shipped one (default `all`) or a folder.
A label may give its policy's and its world model's options, `torch:temperature=0.5+torch-all`,
`mock+torch-all:model=all-ensemble`, so that two settings of one model are rows of the same invocation.

At --workers 1 the agents run in this process, where the torch agents reading one checkpoint share its network and
the logits it remembers (`world_model.shared`): the same answers, but an agent's wall time is then lower after one
that has asked the same questions (the torch policy's rankings, say); at --workers W > 1 each agent's workers are
its own.

An --out that holds runs already is refused unless --resume is given (then each agent's run is continued, with its
configuration checked): the "same invocation" ratios must not mix runs silently.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import click

from icprl_core.bench import BenchConfig, run_bench
from icprl_core.cli import parse_assignments
from icprl_core.metrics import last_attempt
from icprl_core.models import AgentConfig, SearchConfig
from icprl_core.paper import TABLE3
from icprl_core.report import merge_report

AGENTS = "mock,mock+oracle,mock+torch,mock+torch-all,torch,torch+torch-all"
# names that are a component with options: the torch backend with the --torch-all checkpoint as a world model
WORLD_MODELS = {"torch-all": "torch"}
PAPER_ROWS = (11, 36)  # GPT-o3 policy-only, the paper's best ICPRL agent (Qwen-7B P&I GRPO + its world model)


def assignments(body: str, where: str) -> dict:
    """`KEY=VALUE;KEY=VALUE...` as icprl's `--*-option`s read them (VALUE as JSON where it parses); ValueError naming
    `where` otherwise."""
    try:
        return parse_assignments(tuple(filter(None, body.split(";"))), where)
    except click.BadParameter as exc:
        raise ValueError(f"{where}: {exc.message}") from None


def parse_label(label: str) -> tuple[str, dict, str, dict]:
    """`POLICY[:KEY=VALUE;...][+WORLD_MODEL[:KEY=VALUE;...]]` -> (policy, its options, world model, its options);
    `torch:temperature=0.5` is the torch policy at another temperature, `mock+torch-all:model=all-ensemble` MOCK
    judged by another checkpoint, beside the defaults in the same invocation."""
    head, plus, tail = label.partition("+")
    policy, _, body = head.partition(":")
    world_model, _, wm_body = tail.partition(":")
    if not policy or (plus and not world_model):
        raise ValueError(f"--agents {label!r}: expected POLICY[:KEY=VALUE;...][+WORLD_MODEL[:KEY=VALUE;...]]")
    return (policy, assignments(body, f"--agents {label!r}"), world_model,
            assignments(wm_body, f"--agents {label!r}"))


def agent(label: str, args: argparse.Namespace) -> AgentConfig:
    """The AgentConfig of `POLICY[:KEY=VALUE;...][+WORLD_MODEL[:KEY=VALUE;...]]`; MOCK answers unparseable text at
    --invalid-share, the torch policy and torch-all read --torch-all; a label's own options come last."""
    policy, extra, world_model, wm_extra = parse_label(label)
    defaults = {"mock": {"invalid_share": args.invalid_share}, "torch": {"model": args.torch_all}}.get(policy, {})
    options = {**defaults, **extra}
    if not world_model:
        return AgentConfig(policy=policy, policy_options=options)
    name = WORLD_MODELS.get(world_model, world_model)
    wm_options = {**({"model": args.torch_all} if world_model == "torch-all" else {}), **wm_extra}
    return AgentConfig(policy=policy, policy_options=options, world_model=name, world_model_options=wm_options,
                       strategy=args.strategy, search=SearchConfig(samples=args.samples, budget=args.budget))


def row_lines(rows: list[tuple[str, float, float, int, float]]) -> list[str]:
    """One line per (label, S.R.@1, S.R.@K, K, seconds): the ratios to MOCK policy-only and the share of the MOCK to
    MOCK + oracle gap only where this invocation ran those agents (a ratio to another row would read as MOCK's)."""
    base = next(((sr1, srk) for label, sr1, srk, _, _ in rows if parse_label(label)[::2] == ("mock", "")), None)
    oracle = next((srk for label, _, srk, _, _ in rows if parse_label(label)[::2] == ("mock", "oracle")), None)
    lines = []
    for label, sr1, srk, k, seconds in rows:
        r1 = r_k = gap = ""
        if base is not None:
            r1 = f" ({sr1 / base[0]:.1f}x MOCK)" if base[0] else " (MOCK 0)"
            r_k = f" ({srk / base[1]:.2f}x MOCK)" if base[1] else " (MOCK 0)"
            judged = parse_label(label)[::2] not in (("mock", ""), ("mock", "oracle"))
            if judged and oracle is not None and oracle > base[1]:
                gap = f"   closes {100 * (srk - base[1]) / (oracle - base[1]):.0f}% of the MOCK to MOCK+oracle gap"
        last = f"   S.R.@{k} {100 * srk:6.2f}%{r_k}" if k > 1 else ""
        lines.append(f"  {label:<16} S.R.@1 {100 * sr1:6.2f}%{r1}{last}   {seconds:6.0f} s{gap}")
    return lines


def paper_lines(env: str) -> list[str]:
    lines = []
    for row in (r for r in TABLE3 if r.row in PAPER_ROWS):
        rates = row.rates(env)
        if rates:
            cells = "   ".join(f"S.R.@{k} {v:6.2f}%" for k, v in rates.items())
            lines.append(f"  paper #{row.row:02d} {row.label}: {cells}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", default="phyre")
    parser.add_argument("--split", default="test")
    parser.add_argument("--tasks", type=int, default=None)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--strategy", default="auto")
    parser.add_argument("--invalid-share", type=float, default=0.0, help="MOCK's share of unparseable answers")
    parser.add_argument("--agents", default=AGENTS,
                        help="comma-separated POLICY[:KEY=VALUE;...][+WORLD_MODEL]; world models may be "
                             f"{', '.join(WORLD_MODELS)}")
    parser.add_argument("--torch-all", default="all", help="the torch-all and torch policy checkpoint: name or folder")
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--budget", type=int, default=32)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--resume", action="store_true", help="continue the runs in --out")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="icprl-agents-"))
    if not args.resume and out.exists() and any(out.glob("*/config.json")):
        raise SystemExit(f"{out} holds runs already: pass --resume to continue them, or another --out")
    try:
        agents = [(label, agent(label, args)) for label in filter(None, args.agents.split(","))]
    except ValueError as exc:
        parser.error(str(exc))
    rows, dirs = [], []
    for label, agent_config in agents:
        config = BenchConfig(envs=[args.env], split=args.split, tasks=args.tasks, runs=args.runs,
                             workers=args.workers, agent=agent_config)
        started = time.perf_counter()
        summary = run_bench(config, out / label, resume=args.resume)[args.env]
        seconds = time.perf_counter() - started
        k = last_attempt(summary["success_rate_at"])
        rows.append((label, summary["success_rate_at"]["1"], summary["success_rate_at"][str(k)], k, seconds))
        episodes = summary["episodes"]
        dirs.append(out / label)
    print(f"{args.env}, split {args.split}, {episodes} episodes per agent ({args.runs} runs; wall time of this "
          "invocation per agent)")
    print("\n".join(row_lines(rows)))
    print("\n".join(paper_lines(args.env)))
    table, plot = merge_report(dirs, out)
    print(f"table {table}, plot {plot}")


if __name__ == "__main__":
    main()
