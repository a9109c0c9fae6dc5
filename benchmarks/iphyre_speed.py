"""Speed of the `iphyre` simulator: simulated seconds per wall second on one core, no rendering.

Workload (the reference README's): the 40 official games x 15 s at 60 fps with no clicks, the success test after
every step. Baseline: the original simulator (pip `iphyre` 0.2.3, which needs pymunk 6, so it runs in its own virtual
environment, `--baseline-python`), both its batch `IPHYRE.simulate` call and the per-step `env.step` loop that
DeepPHY uses, on the same games in the same invocation; the rounds alternate ours / original so that both see the same
machine load. Prints each rate (best and median of the rounds) and ours as a multiple of each of the original's
(medians). Without `--baseline-python` ours is printed alone and the last line says that the baseline was not run.

    python benchmarks/iphyre_speed.py [--rounds 3] [--baseline-python VENV/bin/python]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

from icprl_core.testing import reference_path
from icprl_envs_phyre.iphyre.physics import MAX_TIME, run_plan
from icprl_envs_phyre.iphyre.tasks import load_task_file

ORIGINAL_SCRIPT = Path(__file__).with_name("iphyre_speed_original.py")
FPS = 60


def ours(games) -> tuple[float, float]:
    """Simulated seconds per wall second and per CPU second over the workload (building each world included)."""
    start, cpu = time.perf_counter(), time.process_time()
    simulated = 0.0
    for game in games:
        simulated += run_plan(game.params, [], FPS).steps / FPS
    return simulated / (time.perf_counter() - start), simulated / (time.process_time() - cpu)


def original(python: str, mode: str) -> tuple[float, float]:
    out = subprocess.run([python, str(ORIGINAL_SCRIPT), mode, str(FPS)], capture_output=True, text=True, check=True)
    figures = json.loads(out.stdout.strip().splitlines()[-1])
    return figures["sim_s_per_wall_s"], figures["sim_s_per_cpu_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", help="default: the one reference_path finds")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline-python", "--original-python", dest="original_python",
                        help="python of a virtualenv with iphyre==0.2.3 and pymunk 6")
    args = parser.parse_args()
    reference_file = args.reference or reference_path("iphyre", "games_and_solutions_dev.json")
    if reference_file is None:
        parser.error("no reference data on this machine: give --reference PATH")
    games = load_task_file(reference_file).games
    results: dict[str, list[tuple[float, float]]] = {"ours": [], "original simulate": [], "original env.step loop": []}
    for _ in range(args.rounds):
        results["ours"].append(ours(games))
        if args.original_python:
            results["original simulate"].append(original(args.original_python, "simulate"))
            results["original env.step loop"].append(original(args.original_python, "step"))
    print(f"workload: {len(games)} official games x {MAX_TIME:g} s at {FPS} fps, no clicks, no rendering, one core")
    print(f"machine load (1-min average) at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    medians = {}
    for name, values in results.items():
        if values:
            wall = sorted(v[0] for v in values)
            cpu = sorted(v[1] for v in values)
            medians[name] = (wall[len(wall) // 2], cpu[len(cpu) // 2])
            print(
                f"{name:24s} simulated s per wall s: best {wall[-1]:7.0f} median {wall[len(wall) // 2]:7.0f};"
                f"  per CPU s: best {cpu[-1]:7.0f} median {cpu[len(cpu) // 2]:7.0f}"
            )
    if not args.original_python:
        print("baseline (the original iphyre): not run; give --baseline-python VENV/bin/python")
        return
    for name in ("original simulate", "original env.step loop"):
        wall, cpu = (a / b for a, b in zip(medians["ours"], medians[name]))
        print(f"ours is {wall:.1f}x the rate of the {name} per wall s ({cpu:.1f}x per CPU s), medians of the same rounds")


if __name__ == "__main__":
    main()
