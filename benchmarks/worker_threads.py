"""Episodes per second with W local workers: the `local` executor (each worker's OpenMP, OpenBLAS and MKL get
cpu_count // W threads) against the baseline of a plain spawn process pool running the same batches with the
libraries' default threads (every worker takes every core: the executor before it shared them). Same jobs, same
batches, in this run; prints both rates, their ratio, and whether the episodes came out the same. The torch world
model runs at `threads=0` here, torch's own thread count, as any library left alone does (by default it fixes one
thread of its own, which no executor changes).

    python benchmarks/worker_threads.py [--env pooltool] [--tasks 16] [--workers 2] [--world-model torch]
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor

from icprl_core.bench import BenchConfig, batches, plan_jobs
from icprl_core.builtins.local_executor import LocalExecutor
from icprl_core.models import AgentConfig
from icprl_core.runner import run_batch


def timed(run) -> tuple[float, list]:
    started = time.perf_counter()
    records = [r for batch in run() for r in batch]
    return time.perf_counter() - started, records


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", default="pooltool")
    parser.add_argument("--tasks", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--world-model", default="torch")
    parser.add_argument("--batch-size", type=int, default=8)
    args = parser.parse_args()
    options = {"threads": 0} if args.world_model == "torch" else {}
    config = BenchConfig(envs=[args.env], tasks=args.tasks,
                         agent=AgentConfig(world_model=args.world_model, world_model_options=options))
    jobs = plan_jobs(config)
    work = functools.partial(run_batch, config.agent)
    spawn = multiprocessing.get_context("spawn")

    def plain():
        with ProcessPoolExecutor(args.workers, mp_context=spawn) as pool:
            yield from pool.map(work, batches(jobs, args.batch_size))

    base_s, base = timed(plain)
    local_s, local = timed(lambda: LocalExecutor(args.workers).run(work, batches(jobs, args.batch_size)))
    same = sorted(r.model_dump_json(exclude={"timing"}) for r in base) == sorted(
        r.model_dump_json(exclude={"timing"}) for r in local)
    cores = os.cpu_count() or 1
    print(f"{args.env}, {len(jobs)} episodes, {args.workers} workers on {cores} cores, MOCK + {args.world_model}")
    print(f"  baseline, plain spawn pool (library default threads): {len(jobs) / base_s:.3f} episodes/s")
    print(f"  local executor ({max(1, cores // args.workers)} threads per worker): {len(jobs) / local_s:.3f} episodes/s"
          f"  ({base_s / local_s:.2f}x the baseline); same episodes: {same}")


if __name__ == "__main__":
    main()
