"""gymnasium ids for the benchmark's environments.

gymnasium 1.x has no plugin entry points, so each env plugin registers its ids from its `icprl` hook (and from its
package `__init__`, so that `gymnasium.make("icprl_envs_phyre:icprl/PHYRE-v0")` works without discovery).
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium


def register_gym_id(gym_id: str, entry_point: str | Callable[..., Any], **kwargs: Any) -> None:
    """Register `gym_id` once; later calls for the same id are no-ops."""
    if gym_id not in gymnasium.registry:
        gymnasium.register(id=gym_id, entry_point=entry_point, kwargs=kwargs or {})
