"""Fidelity of the pymunk Kinetix world against real Kinetix on the 74 official levels.

Replays every reference dev rollout (`random_rollouts_dev.json`: 15 random action sequences per level, made by real
Kinetix 3.0.2 under DeepPHY's protocol) through `KinetixEnv` with the full slot form of each action vector, and
prints, per level and overall: agreement on success-or-not, agreement on the rollouts that succeed in real Kinetix,
and the success rate per size against the real one (the reference's per-size rates over its 30 sequences, and over
the same 15 dev sequences). Entries past the sixth of a vector are ignored, as Kinetix ignores them.

    python benchmarks/kinetix_fidelity.py [--level-dir PATH/kinetix/levels] [--reference PATH]
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from pathlib import Path

from icprl_core.testing import reference_path
from icprl_envs_kinetix.env import KinetixEnv


def slot_form(vector: list[int]) -> dict[str, list[int]]:
    return {"motors": vector[:4], "thrusters": vector[4:]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--level-dir", "--wheel", dest="level_dir", help="kinetix/levels folder (default: installed)")
    parser.add_argument("--reference", type=Path, help="random_rollouts_dev.json (default: the shared reference data)")
    args = parser.parse_args()
    path = args.reference or reference_path("kinetix", "random_rollouts_dev.json")
    if path is None:
        raise SystemExit("no reference rollouts here: pass --reference PATH or set ICPRL_REFERENCE")
    reference = json.loads(path.read_text())
    try:
        env = KinetixEnv(task_set="official", level_dir=args.level_dir, record_keyframes=False, render_mode=None)
    except FileNotFoundError as exc:
        raise SystemExit(str(exc)) from None

    agree, total, agree_real_wins, real_wins = defaultdict(int), defaultdict(int), 0, 0
    ours_rate, real_rate_dev = defaultdict(list), defaultdict(list)
    started = time.perf_counter()
    print(f"{'level':38s} {'agree':>6s} {'ours':>5s} {'real':>5s}")
    for entry in reference["levels"]:
        task_id = f"{entry['size']}/{entry['name']}"
        level_agree, ours_wins = 0, 0
        for rollout in entry["rollouts"]:
            env.reset(options={"task_id": task_id})
            solved = False
            for vector in rollout["actions"]:
                _, _, terminated, truncated, info = env.step(slot_form(vector))
                if not info["valid"]:
                    raise SystemExit(f"{task_id}: reference action {vector} rejected: {info['error']}")
                solved = info["solved"]
                if terminated or truncated:
                    break
            level_agree += solved == rollout["success"]
            ours_wins += solved
            if rollout["success"]:
                real_wins += 1
                agree_real_wins += solved
        n = len(entry["rollouts"])
        real = sum(r["success"] for r in entry["rollouts"])
        agree[entry["size"]] += level_agree
        total[entry["size"]] += n
        ours_rate[entry["size"]].append(ours_wins / n)
        real_rate_dev[entry["size"]].append(real / n)
        print(f"{task_id:38s} {level_agree:3d}/{n:<2d} {ours_wins:5d} {real:5d}")
    elapsed = time.perf_counter() - started

    def mean(values):
        return sum(values) / len(values)

    real_30 = reference["summary_all_30"]["mock_success_rate_by_size"]
    print()
    print(f"outcome agreement: {sum(agree.values()) / sum(total.values()):.2%} of {sum(total.values())} rollouts "
          f"(target >= 93%); " + ", ".join(f"{s} {agree[s] / total[s]:.2%}" for s in ("s", "m", "l")))
    print(f"agreement on real successes: {agree_real_wins}/{real_wins} = {agree_real_wins / real_wins:.2%} "
          "(target >= 80%)")
    print("success rate by size (mean over levels), ours on dev seqs 0-14 | real on dev 0-14 | real on all 30:")
    for size in ("s", "m", "l"):
        ours, dev = mean(ours_rate[size]), mean(real_rate_dev[size])
        print(f"  {size}: {ours:.2%} | {dev:.2%} | {real_30[size]:.2%}  (ours - real30 = {100 * (ours - real_30[size]):+.1f}"
              " points, target within 5)")
    everything = [v for size in ("s", "m", "l") for v in ours_rate[size]]
    print(f"  overall: {mean(everything):.2%} | real all 30: {reference['summary_all_30']['mock_success_rate_overall']:.2%}")
    print(f"replay time {elapsed:.1f} s")


if __name__ == "__main__":
    main()
