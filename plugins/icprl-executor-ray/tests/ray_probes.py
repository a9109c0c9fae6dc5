"""Work functions the tests hand the executor in place of `run_batch` (pickled by value: workers cannot import
the tests)."""

from __future__ import annotations

import os


def where(config, batch):
    """Which node and process ran the batch, which Components object it used, and its thread variables."""
    import ray

    from icprl_core.runner import components

    parts = components(config)
    return [{"node": ray.get_runtime_context().get_node_id(), "pid": os.getpid(), "components": id(parts),
             "threads": {name: os.environ.get(name) for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                                                  "MKL_NUM_THREADS")},
             "item": item} for item in batch]


def crash_on(bad, batch):
    """The worker process dies on the batch holding `bad` (every try), returns the others."""
    if bad in batch:
        os._exit(1)
    return batch
