"""What the tests of the `ray` executor share: the bench they run, how they run it, how they read its records."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

# Nodes notice a dead node within about 2 s instead of Ray's default 30 s (the killed-node test waits on it).
FAST_HEALTH_CHECK = {"RAY_health_check_period_ms": "500", "RAY_health_check_timeout_ms": "500",
                     "RAY_health_check_failure_threshold": "3"}
# 32 episodes of two envs (two plugins), 16 batches of ~0.5 s with the oracle's search: long enough to kill a node
# or interrupt the driver mid-run, short enough for the suite.
BENCH_ARGS = ["--env", "iphyre", "--env", "kinetix", "--tasks", "8", "--runs", "2", "--batch-size", "2",
              "--world-model", "oracle", "--samples", "4", "--budget", "4", "--neighbors", "2", "--temperatures", "2",
              "--seed", "7"]


def icprl(*args: str, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "RAY_AUTH_MODE": "disabled"}
    env.pop("RAY_ADDRESS", None)
    return subprocess.run([sys.executable, "-m", "icprl_core", *args], capture_output=True, text=True, env=env,
                          **kwargs)


def bench_command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "icprl_core", "bench", *BENCH_ARGS, "--out", str(out), *extra]


def records(out: Path) -> dict[tuple, dict]:
    """The episodes of a run keyed by (env, task, run), without their `timing` (the same seed does not reproduce
    it); an episode twice is an error."""
    found: dict[tuple, dict] = {}
    for line in (out / "episodes.jsonl").read_text().splitlines():
        record = json.loads(line)
        record.pop("timing", None)
        key = (record["env"], record["task_id"], record["run"])
        assert key not in found, f"episode {key} recorded twice"
        found[key] = record
    return found
