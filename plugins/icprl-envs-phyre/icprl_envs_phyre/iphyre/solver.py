"""The project's solver for I-PHYRE games: seeded random search over timed plans, then a local search around what it
found, every candidate confirmed by the simulator. Used to prove each game solvable and to record its solutions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from icprl_envs_phyre.iphyre.codec import IPhyreCodec
from icprl_envs_phyre.iphyre.game import Click, GameParams
from icprl_envs_phyre.iphyre.physics import run_plan

CLICK_PROBABILITY = 0.8  # each block is clicked in a random try with this probability (the reference's search)
LATEST_CLICK = 8.0  # s: random clicks land between the first frame and this time
LOCAL_SHIFTS = (-3, -2, -1, 1, 2, 3)  # frames a local-search move shifts one click by


@dataclass
class SearchResult:
    solutions: list[tuple[Click, ...]]
    tries: int  # simulated plans


def frame_time(frame: int, fps: int) -> float:
    """A click time half a frame before `frame`, so the float clock and ceil(t * fps) agree on the frame."""
    return round((frame - 0.5) / fps, 2)


def _plan(frames: dict[int, int], fps: int) -> tuple[Click, ...]:
    return IPhyreCodec.plan([Click(time=frame_time(f, fps), index=i) for i, f in frames.items()]).clicks


def find_solutions(
    params: GameParams, fps: int, rng: np.random.Generator, want: int = 5, max_tries: int = 4000
) -> SearchResult:
    """Up to `want` solving plans with distinct sets of clicked blocks where possible; stops as soon as it has them."""
    n = len(params.eliminable_blocks)
    latest = int(LATEST_CLICK * fps)
    found: dict[tuple[Click, ...], dict[int, int]] = {}
    tries = 0
    while tries < max_tries and len({frozenset(f) for f in found.values()}) < want:
        chosen = [i for i in range(n) if rng.random() < CLICK_PROBABILITY]
        if not chosen:
            continue
        steps = rng.choice(np.arange(1, latest + 1), size=len(chosen), replace=False)
        frames = {i: int(s) for i, s in zip(chosen, steps)}
        plan = _plan(frames, fps)
        tries += 1
        if plan not in found and run_plan(params, plan, fps).solved:
            found[plan] = frames
    for plan, frames in list(found.items()):  # local search around each solution, for knife-edge games
        if len(found) >= want:
            break
        for i in frames:
            for shift in LOCAL_SHIFTS:
                moved = {**frames, i: frames[i] + shift}
                if moved[i] < 1 or len(set(moved.values())) < len(moved):
                    continue
                candidate = _plan(moved, fps)
                tries += 1
                if candidate not in found and run_plan(params, candidate, fps).solved:
                    found[candidate] = moved
    return SearchResult(_diverse(list(found), want), tries)


def _diverse(solutions: list[tuple[Click, ...]], want: int) -> list[tuple[Click, ...]]:
    """`want` solutions, distinct click sets first, then the rest in the order found."""
    picked, sets = [], set()
    for plan in solutions:
        key = frozenset(c.index for c in plan)
        if key not in sets:
            sets.add(key)
            picked.append(plan)
    picked += [p for p in solutions if p not in picked]
    return picked[:want]


def mock_success_rate(params: GameParams, fps: int, rng: np.random.Generator, samples: int) -> float:
    """The share of DeepPHY MOCK plans that solve the game: its per-attempt difficulty for a random agent."""
    codec = IPhyreCodec(len(params.eliminable_blocks))
    wins = sum(run_plan(params, codec.parse(codec.mock(rng, [])).clicks, fps).solved for _ in range(samples))
    return wins / samples
