"""The project's solver: search over action sequences (one action per decision window) for a sequence that makes
green touch blue. Random sequences first, then a beam search guided by the green–blue distance. Every solution it
returns has been replayed from the level's initial state and confirmed."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from icprl_envs_kinetix.codec import KinetixAction, KinetixCodec
from icprl_envs_kinetix.level import Level
from icprl_envs_kinetix.physics import EVENT_GOAL, EVENT_NONE, KinetixWorld
from icprl_envs_kinetix.play import MAX_DECISIONS, REPEAT, run_window


@dataclass(frozen=True)
class Rollout:
    """What one action sequence did: its event (+1, −1, 0) and the env step it ended at (1..256)."""

    event: int
    env_step: int


def replay(level: Level, actions: list[KinetixAction]) -> Rollout:
    """Run a sequence from the initial state under the protocol (idle windows after it ends, up to MAX_DECISIONS)."""
    world = KinetixWorld(level)
    for d in range(MAX_DECISIONS):
        event, steps = run_window(world, actions[d] if d < len(actions) else None)
        if event != EVENT_NONE:
            return Rollout(event, d * REPEAT + steps)
    return Rollout(EVENT_NONE, MAX_DECISIONS * REPEAT)


def random_rollouts(level: Level, codec: KinetixCodec, rng: np.random.Generator, n: int):
    """n uniform random sequences (as MOCK plays) with their outcomes."""
    out = []
    for _ in range(n):
        sequence = [codec.sample(rng) for _ in range(MAX_DECISIONS)]
        result = replay(level, sequence)
        if result.event == EVENT_GOAL:
            sequence = sequence[: (result.env_step - 1) // REPEAT + 1]
        out.append((sequence, result))
    return out


def beam_search(level: Level, codec: KinetixCodec, width: int = 3) -> list[KinetixAction] | None:
    """Breadth-limited search: at each decision every action is tried from each kept prefix; the prefixes with the
    smallest green–blue distance survive. World copies lose chipmunk's warm-start cache, so a found sequence is
    replayed fresh before it counts."""
    actions = codec.actions()
    beam: list[tuple[KinetixWorld, list[KinetixAction]]] = [(KinetixWorld(level), [])]
    for _ in range(MAX_DECISIONS):
        children: list[tuple[float, int, KinetixWorld, list[KinetixAction]]] = []
        for world, prefix in beam:
            for a in actions:
                child = copy.deepcopy(world)
                event, _ = run_window(child, a)
                sequence = [*prefix, a]
                if event == EVENT_GOAL and replay(level, sequence).event == EVENT_GOAL:
                    return sequence
                if event == EVENT_NONE:
                    children.append((child.goal_distance(), len(children), child, sequence))
        if not children:
            return None
        children.sort(key=lambda c: (c[0], c[1]))
        beam = [(c[2], c[3]) for c in children[:width]]
    return None
