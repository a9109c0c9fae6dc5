"""pooltool's 9-ball legality (pooltool.ruleset.nine_ball.is_legal), judged on one shot's events.

The benchmark's default success (DeepPHY's) ignores these rules; `rules="legal"` requires the 9 on a legal shot.
"""

from __future__ import annotations

from dataclasses import dataclass

from icprl_envs_pool.physics import ShotResult

CUE = "cue"
NINE = "9"


@dataclass(frozen=True)
class Verdict:
    """Whether a shot was legal, and pooltool's reason when it was not."""

    legal: bool
    reason: str = ""


def lowest_ball(ids) -> str | None:
    """The lowest-numbered object ball among ids (the one a legal shot must hit first)."""
    numbered = sorted((b for b in ids if b != CUE), key=int)
    return numbered[0] if numbered else None


def judge(shot: ShotResult, on_table_before: list[str], break_shot: bool) -> Verdict:
    """pooltool's rules: a break is legal when the cue ball stays up and a ball is pocketed or four object balls
    reach a cushion; a later shot must hit the lowest ball first, keep the cue ball up, and send a ball to a
    cushion after that first contact or pocket an object ball."""
    pocketed = {b for b, _, _ in shot.pocketed}
    if break_shot:
        if CUE in pocketed:
            return Verdict(False, "Cue ball in pocket!")
        cushioned = {e.ball for e in shot.events if e.kind == "ball_cushion" and e.ball != CUE}
        if pocketed or len(cushioned) >= 4:
            return Verdict(True)
        return Verdict(False, "4 rails must be contacted, or 1 ball potted")
    first = shot.first_ball_hit(CUE)
    if first is None:
        return Verdict(False, "No ball contacted")
    if first != lowest_ball(on_table_before):
        return Verdict(False, "Lowest ball not hit first")
    if CUE in pocketed:
        return Verdict(False, "Cue ball in pocket!")
    contact_t = next(e.t for e in shot.events if e.kind == "ball_ball" and CUE in (e.ball, e.other))
    cushion_after = any(e.kind == "ball_cushion" and e.t >= contact_t for e in shot.events)
    if not cushion_after and not (pocketed - {CUE}):
        return Verdict(False, "Cushion not contacted after first contact")
    return Verdict(True)
