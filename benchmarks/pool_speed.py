"""Shots simulated per second by the pool simulator, one process, no rendering, on the reference MOCK shots (the
starting tables and strikes real pooltool played), with its numba kernels and with its numpy path, beside real
pooltool on the same shots in the same invocation (`--baseline-python`: an interpreter with `pooltool-billiards`
installed, which runs `pool_speed_pooltool.py`). The rounds alternate numpy / compiled / pooltool so that all three
see the same machine load; each figure is the median over the rounds. Without `--baseline-python` our figures are
printed alone and the line says that the baseline was not run.

    python benchmarks/pool_speed.py [--reference ../shared/reference/pooltool] [--shots 600] [--rounds 3]
        [--baseline-python VENV/bin/python]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

from icprl_core.testing import reference_path

from icprl_envs_pool import kernels, physics
from icprl_envs_pool.physics import BallSystem, default_physics

POOLTOOL_SCRIPT = Path(__file__).with_name("pool_speed_pooltool.py")


def ours(shots: list[dict], compiled: bool) -> tuple[dict, list[list[str]]]:
    """Seconds in `simulate` for breaks and later shots, and each shot's pocketed set."""
    physics.use_compiled(compiled)
    phys = default_physics()
    spent = {"break": 0.0, "later": 0.0}
    count = {"break": 0, "later": 0}
    sets = []
    for s in shots:
        system = BallSystem(phys, s["balls_before"])
        system.strike(s["V0"], s["phi"], s["a"], s["b"])
        t0 = time.perf_counter()
        result = system.simulate()
        key = "break" if s["shot"] == 1 else "later"
        spent[key] += time.perf_counter() - t0
        count[key] += 1
        sets.append(sorted(b for b, _, _ in result.pocketed))
    return {"spent": spent, "count": count}, sets


def pooltool(python: str, path: Path, n: int) -> dict:
    out = subprocess.run([python, str(POOLTOOL_SCRIPT), str(path), str(n)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def rate(run: dict, key: str | None = None) -> float:
    keys = [key] if key else list(run["spent"])
    return sum(run["count"][k] for k in keys) / sum(run["spent"][k] for k in keys)


def line(name: str, runs: list[dict]) -> float:
    total = statistics.median(rate(r) for r in runs)
    brk = statistics.median(rate(r, "break") for r in runs)
    later = statistics.median(rate(r, "later") for r in runs)
    rounds = ", ".join(f"{rate(r):.1f}" for r in runs)
    print(f"  {name:<22} {total:6.1f} shots/s  (breaks {brk:.1f}/s, later shots {later:.1f}/s; rounds: {rounds})")
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, default=None, help="real pooltool's data (default: ../shared)")
    parser.add_argument("--shots", type=int, default=600)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline-python", help="an interpreter with pooltool-billiards (0.6.0) installed")
    args = parser.parse_args()
    reference = args.reference or reference_path("pooltool")
    if reference is None or not (reference / "mock_runs_dev.json").exists():
        sys.exit("needs the pooltool reference data (mock_runs_dev.json): give --reference DIR")
    path = reference / "mock_runs_dev.json"
    runs = json.loads(path.read_text())["runs"]
    shots = [s for run in runs for g in run["games"] for s in g["shots"]][: args.shots]

    first_call = None
    if kernels.AVAILABLE:  # the first compiled shot compiles the kernels, or loads them from numba's cache
        physics.use_compiled(True)
        system = BallSystem(default_physics(), shots[0]["balls_before"])
        system.strike(shots[0]["V0"], shots[0]["phi"], shots[0]["a"], shots[0]["b"])
        t0 = time.perf_counter()
        system.simulate()
        first_call = time.perf_counter() - t0
    results: dict[str, list[dict]] = {"numpy": [], "compiled": [], "pooltool": []}
    sets: dict[str, list] = {}
    for _ in range(args.rounds):
        results["numpy"].append(ours(shots, compiled=False)[0])
        if kernels.AVAILABLE:
            run, sets["ours"] = ours(shots, compiled=True)
            results["compiled"].append(run)
        if args.baseline_python:
            results["pooltool"].append(pooltool(args.baseline_python, path, args.shots))
    physics.use_compiled(kernels.AVAILABLE)

    print(f"pool simulator, {len(shots)} reference MOCK shots ({path.name}), one process, median of {args.rounds} "
          f"rounds:")
    numpy_rate = line("ours, numpy path", results["numpy"])
    if kernels.AVAILABLE:
        fast = line("ours, numba kernels", results["compiled"])
        print(f"    numba kernels: {fast / numpy_rate:.2f}x the numpy path's rate; first call {first_call:.2f} s "
              f"(compiles once per machine, then numba's cache loads it)")
    else:
        fast = numpy_rate
        print(f"    numba kernels: not run ({kernels.REASON})")
    if args.baseline_python:
        pt = results["pooltool"]
        base = line(f"pooltool {pt[0]['version']}", pt)
        agree = sum(a == b for a, b in zip(sets.get("ours", []), pt[-1]["pocketed"]))
        print(f"    pooltool's first call {pt[0]['first_call_s']:.2f} s (round 1; its numba cache)")
        print(f"ours is {fast / base:.2f}x pooltool's rate on the same shots (numpy path: {numpy_rate / base:.2f}x); "
              f"same pocketed set on {agree}/{len(shots)} shots")
    else:
        print("baseline pooltool: not run (give --baseline-python VENV/bin/python with pooltool-billiards installed)")


if __name__ == "__main__":
    main()
