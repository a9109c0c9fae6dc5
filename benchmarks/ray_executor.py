"""Episodes per second with the `ray` executor on a two-node Ray cluster of this machine (1 CPU each) against the
baseline, the `local` executor with 2 workers: the same jobs, the same batches, in this run. Also Ray's overhead per
batch (a batch that does nothing, one in flight: submit, schedule, run, return), and whether both gave the same
episodes. Prints both rates and their ratio.

Each executor is timed over its `run` as `icprl bench` drives it: `local` includes starting its worker processes,
`ray` runs on a cluster already up and connected (a cluster outlives runs), after `prepare`.

    pip install ./plugins/icprl-executor-ray
    python benchmarks/ray_executor.py [--env iphyre --env kinetix] [--tasks 20] [--runs 2] [--batch-size 2]
"""

from __future__ import annotations

import argparse
import functools
import os
import tempfile
import time
from pathlib import Path

from icprl_core.bench import BenchConfig, batches, needs, plan_jobs
from icprl_core.builtins.local_executor import LocalExecutor
from icprl_core.models import AgentConfig, SearchConfig
from icprl_core.runner import run_batch
from icprl_executor_ray.executor import RayExecutor
from icprl_executor_ray.testing import LocalCluster

OVERHEAD_BATCHES = 200


def timed(run) -> tuple[float, list]:
    started = time.perf_counter()
    records = [r for batch in run() for r in batch]
    return time.perf_counter() - started, records


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", dest="envs", action="append")
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--batch-size", type=int, default=2)
    args = parser.parse_args()
    # MOCK with the oracle's search (small S and B): batches of about half a second, as in the tests
    agent = AgentConfig(world_model="oracle", search=SearchConfig(samples=4, budget=4, neighbors=2, temperatures=2))
    config = BenchConfig(envs=args.envs or ["iphyre", "kinetix"], tasks=args.tasks, runs=args.runs, agent=agent)
    jobs = plan_jobs(config)
    work = functools.partial(run_batch, config.agent)
    n_batches = len(list(batches(jobs, args.batch_size)))

    local_s, local = timed(lambda: LocalExecutor(2).run(work, batches(jobs, args.batch_size)))

    os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    with tempfile.TemporaryDirectory(prefix="rb", dir="/tmp") as temp, LocalCluster(Path(temp)) as cluster:
        cluster.start_head(cpus=1)
        cluster.add_node(cpus=1)
        executor = RayExecutor(address=cluster.address)
        try:
            executor.prepare(needs(config))
            ray_s, remote = timed(lambda: executor.run(work, batches(jobs, args.batch_size)))
            one_at_a_time = RayExecutor(address=cluster.address, max_in_flight=1)
            list(one_at_a_time.run(len, [[0]] * 20))  # warm: workers up, functions exported
            started = time.perf_counter()
            list(one_at_a_time.run(len, [[0]] * OVERHEAD_BATCHES))
            overhead_ms = 1000 * (time.perf_counter() - started) / OVERHEAD_BATCHES
        finally:
            executor.close()

    same = sorted(r.model_dump_json(exclude={"timing"}) for r in local) == sorted(
        r.model_dump_json(exclude={"timing"}) for r in remote)
    print(f"{', '.join(config.envs)}: {len(jobs)} episodes in {n_batches} batches of {args.batch_size}, MOCK + oracle "
          f"search (S=4, B=4), on {os.cpu_count()} cores")
    print(f"  baseline, local --workers 2:           {len(jobs) / local_s:.2f} episodes/s")
    print(f"  ray, two local nodes of 1 CPU each:    {len(jobs) / ray_s:.2f} episodes/s"
          f"  ({local_s / ray_s:.2f}x the baseline); same episodes: {same}")
    print(f"  Ray's overhead per batch (no-op batch, one in flight): {overhead_ms:.1f} ms")


if __name__ == "__main__":
    main()
