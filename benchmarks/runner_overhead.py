"""Runner overhead per attempt, against stepping the same env with the same actions in a bare loop.

Baseline: the same reset and step the runner takes (`icprl_core.env.start` and `act`, no observation built) with the
recorded action texts, nothing else. Runner: `drive` over `play_episode` (the episode runner with the MOCK policy, history,
records; what `run_batch` runs in a worker, without building the components). Both on
the projectile test env (`tests/plugins/icprl-testenv`), whose physics is nearly free, so the difference is the
runner's own cost. Prints both per-attempt times and their ratio.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "plugins" / "icprl-testenv"))

from icprl_testenv.env import TossEnv  # noqa: E402

from icprl_core.agent import Agent  # noqa: E402
from icprl_core.builtins.mock import MockPolicy  # noqa: E402
from icprl_core.env import act, start  # noqa: E402
from icprl_core.models import AgentConfig, EpisodeJob  # noqa: E402
from icprl_core.runner import drive, play_episode  # noqa: E402

EPISODES = 400
REPEATS = 3


def run_runner(env, jobs):
    policy = MockPolicy()
    records = []
    for job in jobs:
        records += drive([play_episode(env, job, Agent(), AgentConfig(), with_observation=False)], policy, None)
    return records


def run_bare(env, plans):
    for task_id, texts in plans:
        for text in texts:
            start(env, task_id, 0)  # the reset and step the runner takes: no observation built after either
            act(env, text)


def main() -> None:
    env = TossEnv(tasks=40)
    env.record_keyframes = False
    ids = env.task_ids("all")
    jobs = [EpisodeJob(env="toss", task_id=ids[i % len(ids)], run=0, seed=i) for i in range(EPISODES)]
    records = run_runner(env, jobs)
    plans = [(r.task_id, [a.action_text for a in r.attempts]) for r in records]
    attempts = sum(len(t) for _, t in plans)
    best_runner = best_bare = float("inf")
    for _ in range(REPEATS):
        t = time.perf_counter()
        run_runner(env, jobs)
        best_runner = min(best_runner, time.perf_counter() - t)
        t = time.perf_counter()
        run_bare(env, plans)
        best_bare = min(best_bare, time.perf_counter() - t)
    per_runner, per_bare = 1e3 * best_runner / attempts, 1e3 * best_bare / attempts
    print(f"attempts: {attempts} over {EPISODES} episodes (best of {REPEATS})")
    print(f"bare loop (baseline): {per_bare:.4f} ms/attempt")
    print(f"episode runner:       {per_runner:.4f} ms/attempt")
    print(f"runner overhead:      {per_runner - per_bare:.4f} ms/attempt, ratio {per_runner / per_bare:.2f}x")


if __name__ == "__main__":
    main()
