"""What a decision's history says of its candidates, where every attempt restarts from the task's start (PHYRE,
I-PHYRE): the actions that failed, and how near each candidate is to them. The torch policy reads it (`repel`): an
action beside one that failed likely fails too."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from icprl_core.models import Action, DecisionRequest
from icprl_core.protocols import ActionCodec, InvalidAction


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


def distances(codec: ActionCodec, actions: Sequence[Action], failed: Sequence[Action]) -> np.ndarray:
    """d(a, f) of each action a (rows) to each failed attempt f (columns), the codec's distance."""
    return np.array([[codec.distance(a, f) for f in failed] for a in actions], dtype=np.float64).reshape(
        len(actions), len(failed))


def nearness(distance: np.ndarray, epsilon: float) -> np.ndarray:
    """Σ_f exp(−(d(a, f) / ε)² / 2) of each row of `distance`: 1 at a failed action, 0.61 one ε away, 0.14 two, 0
    where nothing failed."""
    d = distance / epsilon
    return np.exp(-0.5 * d**2).sum(axis=1)
