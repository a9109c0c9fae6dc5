"""The `local` executor: episodes in this process (one worker) or in W local worker processes."""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from icprl_core import hookimpl
from icprl_core.models import EpisodeJob, EpisodeRecord
from icprl_core.protocols import EpisodeBatchFn


PARENT_CHECK_S = 1.0
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _start_worker(parent: int, threads: int) -> None:
    """Worker initializer: share the cores between the workers (as loky does), unless the user set the thread
    variables, and exit when the parent is gone (killed, even with SIGKILL) instead of running on.

    The variables reach the math libraries a worker loads after it starts (torch, its OpenMP and MKL); without them
    two workers on two cores run four spinning threads, and a torch world model left at torch's threads runs 3.9x slower
    (`benchmarks/worker_threads.py`)."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, str(threads))

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


class LocalExecutor:
    def __init__(self, workers: int = 1) -> None:
        workers = int(workers)
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def run(self, work: EpisodeBatchFn, batches: Iterable[list[EpisodeJob]]) -> Iterator[list[EpisodeRecord]]:
        if self.workers == 1:
            for batch in batches:
                yield work(batch)
            return
        # spawn, not fork: model backends (torch) and physics engines do not survive a fork reliably
        threads = max(1, (os.cpu_count() or 1) // self.workers)
        self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_start_worker, initargs=(os.getpid(), threads))
        queue = list(batches)
        running = set()
        try:
            while queue or running:
                while queue and len(running) < 2 * self.workers:  # a short queue keeps a kill from losing much
                    running.add(self._pool.submit(work, queue.pop(0)))
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        except BaseException:  # Ctrl-C, a failed batch, or the consumer gone: stop the workers now
            self._terminate()
            raise
        self.close()

    def _terminate(self) -> None:
        """Stop the workers without waiting for their batches (the pool has no public way before Python 3.14)."""
        if self._pool is not None:
            for process in list(getattr(self._pool, "_processes", {}).values()):
                process.terminate()
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


@hookimpl
def icprl_register_executors(register):
    register("local", LocalExecutor)
