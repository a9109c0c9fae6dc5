"""What one shot does to the table, shared by the env and the solver: a pocketed cue ball back on the table, the aim
at the lowest-numbered ball, the strike, and the balls' motion until they rest."""

from __future__ import annotations

import math
from dataclasses import dataclass

from icprl_envs_pool.codec import PoolShot
from icprl_envs_pool.physics import POCKETED, STATIONARY, BallSystem, Physics, ShotResult
from icprl_envs_pool.rules import CUE, lowest_ball

MAX_SHOTS = 15  # shots in a game (DeepPHY)


@dataclass(frozen=True)
class Shot:
    """One shot as played: the table it found (after any re-spot), where it was aimed, and what the balls did."""

    respotted: bool
    before: dict[str, tuple[float, float]]
    start: BallSystem  # the balls just before the strike (for drawing the shot's frames)
    target: str | None
    phi: float
    result: ShotResult

    @property
    def pocketed(self) -> list[str]:
        """The balls this shot pocketed, the cue ball among them if it scratched, in the order they fell."""
        return [ball for ball, _, _ in self.result.pocketed]


def aim_at(cue_xy, target_xy) -> float:
    """pooltool's `aim.at_ball`: the direction (degrees, counter-clockwise from +x) from the cue ball to the target."""
    return math.degrees(math.atan2(target_xy[1] - cue_xy[1], target_xy[0] - cue_xy[0])) % 360.0


def free_spot(phys: Physics, balls: dict[str, tuple[float, float]], spot: tuple[float, float]) -> tuple[float, float]:
    """`spot` if no ball covers it, else the nearest point (on a R/8 grid) where the cue ball fits."""
    R, w, l = phys.ball.R, phys.table.w, phys.table.l
    step = R / 8

    def fits(p):
        return R <= p[0] <= w - R and R <= p[1] <= l - R and all(math.dist(p, q) >= 2 * R for q in balls.values())

    if fits(spot):
        return spot
    for ring in range(1, 400):
        span = range(-ring, ring + 1)
        cands = [(spot[0] + i * step, spot[1] + j * step) for i in span for j in span if max(abs(i), abs(j)) == ring]
        cands = sorted((p for p in cands if fits(p)), key=lambda p: (math.dist(p, spot), p))
        if cands:
            return cands[0]
    raise RuntimeError("no free spot for the cue ball")


def respot_cue(system: BallSystem) -> bool:
    """DeepPHY's re-spot: a pocketed cue ball comes back at rest at (w/2, l/4), nudged off any ball sitting there.
    True when it did."""
    i = system.index(CUE)
    if system.s[i] != POCKETED:
        return False
    others = {b: p for b, p in system.positions().items() if b != CUE}
    system.r[i] = free_spot(system.phys, others, system.phys.respot_xy)
    system.v[i] = 0.0
    system.w[i] = 0.0
    system.s[i] = STATIONARY
    return True


def take_shot(system: BallSystem, action: PoolShot, record: bool = False) -> Shot:
    """Play one shot on `system` (changed in place): re-spot, aim (`action.phi`, else at the lowest ball), strike,
    simulate. `record` keeps the shot's timeline for drawing."""
    respotted = respot_cue(system)
    before = system.positions()
    target = lowest_ball(before)
    phi = action.phi if action.phi is not None else aim_at(before[CUE], before[target])
    start = system.copy()
    system.strike(action.V0, phi, action.a, action.b)
    result = system.simulate(record=record)
    return Shot(respotted, before, start, target, phi, result)
