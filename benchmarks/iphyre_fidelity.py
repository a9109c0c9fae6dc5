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

from icprl_envs_phyre.iphyre.game import Click, GameParams
from icprl_envs_phyre.iphyre.physics import run_plan

DEFAULT_REFERENCE = "/work/shared/reference/iphyre/games_and_solutions_dev.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", default=DEFAULT_REFERENCE)
    args = parser.parse_args()
    with open(args.reference) as f:
        reference = json.load(f)
    totals: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0, 0])  # plans, outcome ok, solved, step ok, frames ok
    print(f"pymunk {pymunk.version}; reference {reference['source']['physics']}, split {reference['split']}")
    print(f"{'game':26s} {'plans':>5s} {'outcome':>8s} {'solved-step':>11s} {'click-frames':>12s}")
    for game in reference["games"]:
        params = GameParams.model_validate(game["params"])
        row = [0, 0, 0, 0, 0]
        for fps_text, run in game["runs"].items():
            fps = int(fps_text)
            plans = [({"actions": [], **run["no_action"]}, True)] + [(s, False) for s in run["solving"] + run["failing"]]
            for seq, _ in plans:
                clicks = [Click.model_validate(a) for a in seq["actions"]]
                ours = run_plan(params, clicks, fps)
                row[0] += 1
                row[1] += ours.solved == seq["solved"]
                if seq["solved"]:
                    row[2] += 1
                    row[3] += ours.solved and ours.steps == seq["solved_step"]
                row[4] += ours.click_steps == seq.get("click_steps", [])
        for k in ("all", game["name"]):
            totals[k] = [a + b for a, b in zip(totals[k], row)]
        print(f"{game['name']:26s} {row[0]:5d} {row[1]:>4d}/{row[0]:<3d} {row[3]:>6d}/{row[2]:<4d} {row[4]:>7d}/{row[0]:<4d}")
    n, ok, solved, step_ok, frames_ok = totals["all"]
    print(
        f"overall: outcome agrees on {ok}/{n} plans ({100 * ok / n:.2f} %, baseline: the original, 100 %; target >= 99 %); "
        f"solved plans on the original's step {step_ok}/{solved}; click frames equal {frames_ok}/{n} "
        "(plans include each game's empty plan at both frame rates)"
    )


if __name__ == "__main__":
    main()
