"""Fidelity of the pool simulator against real pooltool 0.6.0 (reference single shots, dev half).

Prints: the share of cases where both outcomes agree (object ball pocketed or not, cue ball scratched or not), the
same share over the cases where pooltool pockets the object ball, and each outcome alone; then, as a harder check,
the share of reference MOCK shots (full tables) whose pocketed set we reproduce exactly.

    python benchmarks/pool_fidelity.py [--reference DIR] [--mock-shots 300]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from icprl_core.testing import reference_path
from icprl_envs_pool.physics import BallSystem, default_physics
from icprl_envs_pool.rules import judge


def single_shots(path: Path) -> None:
    phys = default_physics()
    cases = json.loads(path.read_text())["cases"]
    both = obj = cue = potted = potted_both = 0
    for c in cases:
        system = BallSystem(phys, {"cue": c["cue_xy"], "1": c["obj_xy"]})
        system.strike(c["V0"], c["phi"], c["a"], c["b"])
        down = {b for b, _, _ in system.simulate().pocketed}
        ok_obj, ok_cue = ("1" in down) == c["obj_pocketed"], ("cue" in down) == c["cue_scratch"]
        both += ok_obj and ok_cue
        obj += ok_obj
        cue += ok_cue
        if c["obj_pocketed"]:
            potted += 1
            potted_both += ok_obj and ok_cue
    n = len(cases)
    print(f"single shots ({path.name}, {n} cases)")
    print(f"  both outcomes agree:                 {both}/{n} = {100 * both / n:.1f}%   (target >= 90%)")
    share = 100 * potted_both / potted
    print(f"  ... where pooltool pots the object:  {potted_both}/{potted} = {share:.1f}%   (target >= 85%)")
    print(f"  object pocketed-or-not agrees:       {obj}/{n} = {100 * obj / n:.1f}%")
    print(f"  cue scratched-or-not agrees:         {cue}/{n} = {100 * cue / n:.1f}%")


def mock_shots(path: Path, limit: int) -> None:
    phys = default_physics()
    runs = json.loads(path.read_text())["runs"]
    shots = [s for run in runs for g in run["games"] for s in g["shots"]][:limit]
    same = verdicts = 0
    for s in shots:
        system = BallSystem(phys, s["balls_before"])
        system.strike(s["V0"], s["phi"], s["a"], s["b"])
        result = system.simulate()
        if {b for b, _, _ in result.pocketed} == {p["ball"] for p in s["pocketed"]}:
            same += 1
            verdict = judge(result, list(s["balls_before"]), break_shot=s["shot"] == 1)
            verdicts += (verdict.legal, verdict.reason) == (s["pooltool_legal"], s["pooltool_reason"])
    print(f"reference MOCK shots ({path.name}, first {len(shots)}): same pocketed set {same}/{len(shots)} = "
          f"{100 * same / len(shots):.1f}%; of those, same 9-ball verdict and reason as pooltool's ruleset "
          f"{verdicts}/{same} = {100 * verdicts / same:.1f}%")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, help="real pooltool's data, dev half (default: ../shared)")
    parser.add_argument("--mock-shots", type=int, default=300)
    args = parser.parse_args()
    reference = args.reference or reference_path("pooltool")
    if reference is None or not (reference / "single_shots_dev.json").exists():
        parser.error("needs the pooltool reference data (single_shots_dev.json): give --reference DIR")
    single_shots(reference / "single_shots_dev.json")
    if args.mock_shots > 0:
        mock_shots(reference / "mock_runs_dev.json", args.mock_shots)


if __name__ == "__main__":
    main()
