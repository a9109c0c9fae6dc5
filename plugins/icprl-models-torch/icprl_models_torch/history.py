"""What a decision's history says of its candidates, where every attempt restarts from the task's start (PHYRE,
I-PHYRE): the actions that failed, and how near each candidate is to them. The torch policy reads it (`repel`): an
action beside one that failed likely fails too."""

from __future__ import annotations

import numpy as np

from icprl_core.models import DecisionRequest
from icprl_core.protocols import InvalidAction


def failed_attempts(request: DecisionRequest) -> list:
    """The actions of earlier failed attempts where every attempt starts from the task's initial state and is one
    action (elsewhere an earlier attempt's action says nothing of this state)."""
    protocol = request.protocol
    if not protocol.resets_between_attempts or protocol.max_steps_per_attempt > 1:
        return []
    out = []
    for entry in request.history:
        try:
            out.append(request.codec.parse(entry.action_text))
        except InvalidAction:
            continue
    return out


def nearness(request: DecisionRequest, pool: list[str]) -> np.ndarray:
    """Σ_f exp(−(d(a, f) / ε)² / 2) of each candidate a over the decision's failed attempts f: 1 at a failed action,
    0.61 one ε away, 0.14 two."""
    codec, failed = request.codec, failed_attempts(request)
    if not failed:
        return np.zeros(len(pool))
    d = np.array([[codec.distance(codec.parse(text), f) for f in failed] for text in pool]) / codec.epsilon
    return np.exp(-0.5 * d**2).sum(axis=1)
