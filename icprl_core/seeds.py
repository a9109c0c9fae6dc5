"""Seeds derived from content, never from scheduling: same run seed ⇒ same results whatever the number of workers."""

from __future__ import annotations

import hashlib


def derive_seed(*parts: object) -> int:
    """A 63-bit seed from the parts' text (stable across processes and Python's hash seed)."""
    digest = hashlib.sha256("\x1f".join(str(p) for p in parts).encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def episode_seed(run_seed: int, run: int, env: str, task_id: str) -> int:
    """The seed of one episode, from the run seed, the run index and the task."""
    return derive_seed("episode", run_seed, run, env, task_id)
