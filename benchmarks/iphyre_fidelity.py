"""Fidelity of the `iphyre` simulator against the original (iphyre 0.2.3 on pymunk 6.11.1).

Replays every dev plan of the reference data (and each game's empty plan) at the frame rate it was recorded at and
prints, per game and overall, how often our outcome (solved or not) agrees with the original's, how often a solved
plan ends on the original's step, and how often the clicks land on the original's frames. Baseline: the original
itself, 100 % by definition; the issue asks for >= 99 % outcome agreement.

    python benchmarks/iphyre_fidelity.py [--reference PATH]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import pymunk

from icprl_core.testing import reference_path
from icprl_envs_phyre.iphyre.game import Click, GameParams
from icprl_envs_phyre.iphyre.physics import run_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", help="default: the one reference_path finds")
    args = parser.parse_args()
    reference_file = args.reference or reference_path("iphyre", "games_and_solutions_dev.json")
    if reference_file is None:
        parser.error("no reference data on this machine: give --reference PATH")
    with open(reference_file) as f:
        reference = json.load(f)
    # per key: plans, outcome agrees, solved by the original, solved on the original's step, click frames equal
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0, 0])
    print(f"pymunk {pymunk.version}; reference {reference['source']['physics']}, split {reference['split']}")
    print(f"{'game':26s} {'plans':>5s} {'outcome':>8s} {'solved-step':>11s} {'click-frames':>12s}")
    for game in reference["games"]:
        params = GameParams.model_validate(game["params"])
        for fps_text, run in game["runs"].items():
            fps = int(fps_text)
            for kind, seq in [("empty plans", {"actions": [], **run["no_action"]})] + [
                (f"dev plans at {fps} fps", s) for s in run["solving"] + run["failing"]
            ]:
                ours = run_plan(params, [Click.model_validate(a) for a in seq["actions"]], fps)
                row = [
                    1,
                    ours.solved == seq["solved"],
                    seq["solved"],
                    seq["solved"] and ours.solved and ours.steps == seq["solved_step"],
                    ours.click_steps == seq.get("click_steps", []),
                ]
                for key in (game["name"], kind, "all"):
                    totals[key] = [t + int(r) for t, r in zip(totals[key], row)]
        n, ok, solved, step_ok, frames_ok = totals[game["name"]]
        print(f"{game['name']:26s} {n:5d} {ok:>4d}/{n:<3d} {step_ok:>6d}/{solved:<4d} {frames_ok:>7d}/{n:<4d}")
    for key in ("dev plans at 60 fps", "dev plans at 10 fps", "empty plans", "all"):
        n, ok, solved, step_ok, frames_ok = totals[key]
        print(
            f"{key:20s}: outcome agrees {ok}/{n} ({100 * ok / n:.2f} %), solved plans on the original's step "
            f"{step_ok}/{solved}, click frames equal {frames_ok}/{n}"
        )
    print("baseline: the original simulator itself (100 % by definition); the issue asks for >= 99 % outcome agreement")

if __name__ == "__main__":
    main()
