"""The torch world model judged on the actions the torch policy actually ranks: each held-out task's candidates at
its start (the codec's enumeration, else its uniform samples), labelled by simulation, against the curated held-out
examples' AUROC (`torch_wm_heldout.py`), whose failures are uniform samples and whose successes are recorded
solutions, two populations a network can tell apart by their form (I-PHYRE's solutions leave blocks unclicked).

Per env, the first --tasks test tasks (the `all` checkpoint held each env's test split out; PHYRE its first 150),
--candidates of the policy's pool per task (a seeded subset), each labelled as curation labels (`curate.
simulate_label`: in a multi-step env the action kept to the attempt's end). Printed: the AUROC of the scores centred
per task (what ranking within a task needs; a constant score gives 0.500), the share of tasks whose top-scored
candidate solves, and its baseline from the same candidates: the share of them that solve (what a candidate drawn
at random scores, the policy's answer with no network).

    python benchmarks/torch_wm_candidates.py [--env iphyre ...] [--tasks 40] [--candidates 128] [--model all]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from icprl_core.curate import simulate_label
from icprl_core.env import start
from icprl_core.models import DecisionRequest
from icprl_core.plugins import registry
from icprl_models_torch.policy import TorchPolicy
from icprl_models_torch.train import auroc

ENVS = ("phyre", "iphyre", "kinetix", "pooltool", "angrybirds", "cutrope")


def measure(policy: TorchPolicy, name: str, tasks: int, candidates: int) -> dict:
    env = registry().make_environment(name)
    centred, labels, top, share = [], [], [], []
    for task_id in env.task_ids("test")[:tasks]:
        start(env, task_id)
        rng = np.random.default_rng(0)
        request = DecisionRequest(env=name, task_id=task_id, protocol=env.protocol, observation=env.observation,
                                  attempt=1, seed=0, codec=env.codec)
        pool = policy.pool(request, rng)
        pool = [pool[i] for i in sorted(rng.choice(len(pool), min(candidates, len(pool)), replace=False))]
        scores = policy.scores([(request, text) for text in pool])
        solved = np.array([simulate_label(env, task_id, text)["solved"] for text in pool], dtype=float)
        centred += list(scores - scores.mean())
        labels += list(solved)
        top.append(solved[int(np.argmax(scores))])
        share.append(solved.mean())
    return {"auroc": auroc(np.array(centred), np.array(labels)), "top": float(np.mean(top)),
            "share": float(np.mean(share)), "tasks": len(top), "pairs": len(labels), "solving": int(sum(labels))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", action="append", default=None, help=f"repeatable; default: {', '.join(ENVS)}")
    parser.add_argument("--tasks", type=int, default=40)
    parser.add_argument("--candidates", type=int, default=128)
    parser.add_argument("--model", default="all")
    args = parser.parse_args()
    policy = TorchPolicy(model=args.model, threads=1)
    print(f"torch world model {args.model!r} on the torch policy's candidates, first {args.tasks} test tasks per env, "
          f"{args.candidates} candidates each")
    print(f"  {'env':<11} {'pairs':>6} {'solving':>7} | {'AUROC (per task)':>16} | {'top-1 solves':>12} | "
          f"{'random candidate solves (baseline)':>34} | seconds")
    for name in args.env or ENVS:
        started = time.perf_counter()
        m = measure(policy, name, args.tasks, args.candidates)
        auc = f"{m['auroc']:.3f}" if m["auroc"] is not None else "n/a"
        print(f"  {name:<11} {m['pairs']:>6} {m['solving']:>7} | {auc:>16} | {m['top']:>12.3f} | {m['share']:>34.3f} | "
              f"{time.perf_counter() - started:.0f}", flush=True)


if __name__ == "__main__":
    main()
