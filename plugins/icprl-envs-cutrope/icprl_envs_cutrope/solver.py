"""The project's solver: a beam search over action sequences (waiting included), each candidate replayed exactly.

pymunk cannot restore a copied world exactly (joint impulses are not copied), so every sequence is simulated from
the level's start: what the solver returns is what the env will replay.
"""

from __future__ import annotations

from icprl_envs_cutrope.codec import CutRopeAction, CutRopeCodec
from icprl_envs_cutrope.levels import Level
from icprl_envs_cutrope.physics import CutRopeWorld
from icprl_envs_cutrope.play import MAX_STEPS, scene_view, step_world

BEAM = 6
STATE_CELL = 6.0  # px: sequences that leave the candy in the same cell with the same objects used are one state


def replay(level: Level, actions: list[CutRopeAction]) -> CutRopeWorld:
    """The world after `actions` from the level's start (the rest are skipped once the candy is eaten or lost)."""
    world = CutRopeWorld(level)
    for action in actions:
        if world.state.status != "running":
            break
        step_world(world, action)
    return world


def codec_for(world: CutRopeWorld) -> CutRopeCodec:
    """A codec bound to `world`, whose `actions()` are the actions valid in it now."""
    return CutRopeCodec(lambda: scene_view(world))


def solve(level: Level, max_sims: int = 400) -> list[CutRopeAction] | None:
    """A sequence of at most 10 actions that gets the candy eaten, or None within `max_sims` simulated sequences
    (a count, not a time, so that the answer does not depend on the machine)."""
    beam: list[tuple[CutRopeAction, ...]] = [()]
    sims = 0
    for _depth in range(MAX_STEPS):
        scored: dict[tuple, tuple[float, tuple[CutRopeAction, ...]]] = {}
        for prefix in beam:
            parent = replay(level, list(prefix))
            for action in codec_for(parent).actions():
                if sims >= max_sims:
                    return None
                sequence = (*prefix, action)
                world = replay(level, list(sequence))
                sims += 1
                if world.state.status == "eaten":
                    return list(sequence)
                if world.state.status == "lost":
                    continue
                key = _state_key(world)
                score = world.progress() + 0.5 * world.closest_progress()
                if key not in scored or scored[key][0] < score:
                    scored[key] = (score, sequence)
        if not scored:
            return None
        beam = [seq for _, seq in sorted(scored.values(), key=lambda item: -item[0])[:BEAM]]
    return None


def _state_key(world: CutRopeWorld) -> tuple:
    x, y = world.candy_position()
    s = world.state
    return (
        round(x / STATE_CELL), round(y / STATE_CELL), frozenset(s.pins_cut), frozenset(s.active_attached),
        frozenset(s.active_cut), frozenset(s.bubbles_popped), s.bubble_holding,
    )
