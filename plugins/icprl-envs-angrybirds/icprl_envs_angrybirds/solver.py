"""The project's solver: search over shot sequences in the real simulator, and a replay check for recorded solutions.

Greedy best-first over birds: from the state after the shots so far (rebuilt by replay; the world is deterministic),
try every shot of a coarse grid, keep the `beam` best by (pigs destroyed, damage dealt to the pigs left), and go on
with the next bird; the first sequence that clears the level is the solution. The grid is part of the codec's
discretized space, so every solution is a sequence of canonical actions.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from icprl_envs_angrybirds.codec import Shot
from icprl_envs_angrybirds.levels import Level
from icprl_envs_angrybirds.physics import World

GRID_ANGLES = tuple(range(0, 91, 5))
GRID_POWERS = tuple(round(0.4 + 0.05 * i, 2) for i in range(13))


def play(level: Level, shots: Iterable[Shot], life_quirk: bool = False) -> World:
    """The world after the shots (birds beyond the level's count are ignored)."""
    world = World(level, life_quirk=life_quirk)
    for shot in list(shots)[: len(level.birds)]:
        world.shoot(shot.angle, shot.power)
    return world


def solves(level: Level, shots: Sequence[Shot]) -> bool:
    return play(level, shots).solved


def _score(world: World) -> tuple[int, float]:
    pigs = world.alive("pig")
    wounds = sum(world.catalog.pigs[p.type].life - p.life for p in pigs)
    return (world.pigs_total - len(pigs), wounds)


def solve(level: Level, beam: int = 2, grid: Sequence[Shot] | None = None) -> list[Shot] | None:
    """A shot sequence that clears the level, or None if the search finds none."""
    grid = list(grid) if grid is not None else [Shot(angle=a, power=p) for a in GRID_ANGLES for p in GRID_POWERS]
    frontier: list[list[Shot]] = [[]]
    for _ in level.birds:
        scored = []
        for prefix in frontier:
            for shot in grid:
                world = play(level, [*prefix, shot])
                if world.solved:
                    return [*prefix, shot]
                scored.append((_score(world), len(scored), [*prefix, shot]))
        scored.sort(key=lambda item: (-item[0][0], -item[0][1], item[1]))
        frontier = [seq for _, _, seq in scored[:beam]]
    return None
