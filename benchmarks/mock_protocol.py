"""The paper's whole MOCK protocol as `icprl bench` runs it: every env's whole test split, 3 runs, `--workers 2`.

Prints, per env, MOCK's S.R. (mean ± std over runs) beside the paper's MOCK row and the band it must sit in, the wall
time, and where the workers' time went (simulation, rendering, model calls, from `summary.json`). With
`--baseline-python VENV/bin/python` (an interpreter with another checkout of the project installed) it runs the same
commands there in the same invocation, prints that wall time beside ours, and checks that both wrote the same records.

    python benchmarks/mock_protocol.py [--runs 3] [--workers 2] [--env E ...] [--baseline-python PATH] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from icprl_core.metrics import last_attempt
from icprl_core.report import PAPER_MOCK

# The paper's MOCK row (Table 3) per env: S.R. at attempt 1 and at the env's last attempt, in percent.
PAPER = {env: (rates[1], rates[max(rates)]) for env, rates in PAPER_MOCK.items()}
# DeepPHY's PHYRE MOCK answered 10% unparseable text; the other envs' MOCK answers always parse.
POLICY_OPTIONS = {"phyre": ["--policy-option", "invalid_share=0.1"]}
TIMINGS = {"timing", "duration_s"}  # what each version measures of an episode's time
BAND = (0.5, 1.5)  # MOCK is random: a figure within half and one and a half times the paper's (±2 points) is in band
SLACK = 2.0


def bench(python: str, env: str, runs: int, workers: int, seed: int, out: Path) -> tuple[float, dict]:
    python, out = os.path.abspath(python), out.absolute()  # abspath keeps a venv's symlinked interpreter
    args = [python, "-m", "icprl_core", "bench", "--env", env, "--policy", "mock", "--runs", str(runs),
            "--workers", str(workers), "--seed", str(seed), "--out", str(out), *POLICY_OPTIONS.get(env, [])]
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    # run outside the repository: `python -m` puts the working folder first on sys.path, where this checkout's
    # icprl_core would shadow the one installed beside the baseline's interpreter
    done = subprocess.run(args, capture_output=True, text=True, cwd=out.parent)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args[2:])} failed: {done.stderr.strip().splitlines()[-1:]}")
    summary = json.loads((out / "summary.json").read_text())[env]
    if summary.get("errors"):
        first = next(r["error"] for r in records(out).values() if r.get("error"))
        raise SystemExit(f"{python} {' '.join(args[2:])}: {summary['errors']} episodes failed, the first with: {first}")
    return wall, summary


def records(out: Path) -> dict[tuple, dict]:
    """The episodes of a run by (env, task, run)."""
    found = {}
    for line in (out / "episodes.jsonl").read_text().splitlines():
        record = json.loads(line)
        found[(record["env"], record["task_id"], record["run"])] = record
    return found


def same_records(ours: Path, theirs: Path) -> tuple[bool, set[str]]:
    """Whether both runs wrote the same episodes, field for field wherever both versions have the field (timings
    aside: the same seed does not reproduce them); and the fields only one version writes."""
    one_sided: set[str] = set()

    def same(a, b, path: str) -> bool:
        if isinstance(a, dict) and isinstance(b, dict):
            one_sided.update(f"{path}/{k}" for k in set(a) ^ set(b))
            return all(same(a[k], b[k], f"{path}/{k}") for k in set(a) & set(b) - TIMINGS)
        if isinstance(a, list) and isinstance(b, list):
            return len(a) == len(b) and all(same(x, y, f"{path}[]") for x, y in zip(a, b))
        return a == b

    a, b = records(ours), records(theirs)
    return a.keys() == b.keys() and all(same(a[k], b[k], "") for k in a), one_sided - {f"/{t}" for t in TIMINGS}


def in_band(value: float, paper: float) -> bool:
    return BAND[0] * paper - SLACK <= value <= BAND[1] * paper + SLACK


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", action="append", choices=sorted(PAPER), help="default: all six")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline-python", help="an interpreter with the baseline checkout installed")
    parser.add_argument("--out", type=Path, help="keep the runs here (default: a temporary folder)")
    args = parser.parse_args()
    envs = args.env or list(PAPER)
    root = args.out or Path(tempfile.mkdtemp(prefix="mock-protocol-"))
    pythons = {"this checkout": sys.executable}
    if args.baseline_python:
        pythons["baseline"] = args.baseline_python
    walls = {label: 0.0 for label in pythons}
    added: set[str] = set()
    print(f"MOCK, whole test splits, {args.runs} runs, --workers {args.workers}, seed {args.seed}; runs in {root}")
    print(f"{'env':<11} {'episodes':>8} {'S.R.@1':>15} {'S.R.@K':>18} {'paper @1 / @K':>15}  band  "
          f"{'wall s':>7} {'sim':>5} {'render':>6} {'model':>5} {'setup':>5} {'other':>5}" + ("  baseline s  same records"
                                                                               if args.baseline_python else ""))
    for env in envs:
        results = {}
        for label, python in pythons.items():
            out = root / label.replace(" ", "-") / env
            results[label] = bench(python, env, args.runs, args.workers, args.seed, out) + (out,)
            walls[label] += results[label][0]
        wall, summary, out = results["this checkout"]
        rates, stds = summary["success_rate_at"], summary.get("success_rate_at_std") or {}
        k = str(last_attempt(rates))

        def rate(at: str) -> str:
            std = stds.get(at)
            return f"{100 * rates[at]:6.2f}" + (f" ± {100 * std:5.2f}" if std is not None else "")

        paper = PAPER[env]
        band = in_band(100 * rates["1"], paper[0]) and in_band(100 * rates[k], paper[1])
        timing = summary.get("timing", {})
        worker = timing.get("worker_s") or float("nan")
        shares = [timing.get(key, float("nan")) / worker for key in ("simulate_s", "render_s", "model_s", "setup_s")]
        other = 1 - sum(shares)
        line = (f"{env:<11} {summary['episodes']:>8} {rate('1'):>15} {('@' + k + ' ' + rate(k)):>18} "
                f"{paper[0]:>6.2f} / {paper[1]:<6.2f}  {'in ' if band else 'OUT'}   {wall:7.1f} "
                + " ".join(f"{100 * s:4.0f}%" for s in (*shares, other)))
        if args.baseline_python:
            base_wall, _, base_out = results["baseline"]
            same, one_sided = same_records(out, base_out)
            added.update(one_sided)
            line += f"  {base_wall:10.1f}  {'yes' if same else 'NO'}"
        print(line)
    print(f"wall time, all envs: {walls['this checkout']:.1f} s" + (
        f"; baseline {walls['baseline']:.1f} s ({walls['baseline'] / walls['this checkout']:.2f}x as long)"
        if args.baseline_python else "; baseline not run (give --baseline-python)"))
    if added:
        print(f"fields written by one version only (not compared): {', '.join(sorted(added))}")


if __name__ == "__main__":
    main()
