"""Shots simulated per second by the pool simulator, one process, no rendering, on the reference MOCK shots (the
same starting tables and strikes pooltool timed), beside pooltool 0.6.0's 38 shots/s measured on this machine type.

    python benchmarks/pool_speed.py [--reference ../shared/reference/pooltool] [--shots 600]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from icprl_envs_pool.physics import BallSystem, default_physics

REFERENCE = Path(__file__).resolve().parents[2] / "shared/reference/pooltool"  # real pooltool's data, dev half

POOLTOOL_SHOTS_PER_S = 38.0  # reference README: 3648 MOCK shots in 96 s of simulate time, after its JIT warm-up


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, default=REFERENCE)
    parser.add_argument("--shots", type=int, default=600)
    args = parser.parse_args()
    runs = json.loads((args.reference / "mock_runs_dev.json").read_text())["runs"]
    shots = [s for run in runs for g in run["games"] for s in g["shots"]][: args.shots]
    phys = default_physics()
    spent = {True: 0.0, False: 0.0}
    count = {True: 0, False: 0}
    events = 0
    for s in shots:
        system = BallSystem(phys, s["balls_before"])
        system.strike(s["V0"], s["phi"], s["a"], s["b"])
        t0 = time.perf_counter()
        result = system.simulate()
        spent[s["shot"] == 1] += time.perf_counter() - t0
        count[s["shot"] == 1] += 1
        events += len(result.events)
    total_t, total_n = spent[True] + spent[False], count[True] + count[False]
    rate = total_n / total_t
    print(f"pool simulator: {rate:.1f} shots/s over {total_n} reference MOCK shots "
          f"({events / total_n:.1f} collisions/shot)")
    print(f"  breaks: {count[True] / spent[True]:.1f} shots/s ({count[True]}); later shots: "
          f"{count[False] / spent[False]:.1f} shots/s ({count[False]})")
    print(f"baseline pooltool 0.6.0: {POOLTOOL_SHOTS_PER_S:.0f} shots/s (after its 25 s first-call compilation); "
          f"ours is {rate / POOLTOOL_SHOTS_PER_S:.2f}x pooltool, with no compilation step")


if __name__ == "__main__":
    main()
