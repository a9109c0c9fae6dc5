"""The solver against pooltool's equations and the reference strike response (real simulator, no mocks)."""

import math

import numpy as np
import pytest

from icprl_envs_pool.physics import (
    POCKETED,
    STATIONARY,
    BallSystem,
    cue_strike,
    default_physics,
    resolve_ball_ball,
    stronge_compliant,
)

PHYS = default_physics()
W, L = PHYS.table.w, PHYS.table.l
# the straight-in corner layout of the reference single shots (layout 0): ball 1 aimed at the top-right pocket
CUE, OBJ, PHI = (0.38209324112129023, 1.0924506418327813), (0.7, 1.55), 55.20830338479671


def test_centre_hit_leaves_at_1_538_v0_and_off_centre_trades_speed_for_spin():
    v, w = cue_strike(PHYS, 2.0, 90.0, 0.0, 0.0)
    assert math.hypot(*v) == pytest.approx(3.0769356000634924, rel=1e-12)  # reference strike response, option 4
    assert np.allclose(w, 0.0)
    v, w = cue_strike(PHYS, 2.0, 90.0, 0.5, 0.5)  # reference: 1.5686 m/s, w = (-68.62, 0, -68.62)
    assert math.hypot(*v) == pytest.approx(1.5686307057385742, rel=1e-12)
    assert w == pytest.approx([-68.61901599906273, 0.0, -68.61901599906273], abs=1e-9)


def test_side_spin_squirts_about_1_9_degrees_to_the_shooters_right():
    v, _ = cue_strike(PHYS, 5.0, 90.0, 0.5, 0.0)
    deviation = math.degrees(math.atan2(v[1], v[0])) - 90.0
    assert deviation == pytest.approx(-1.885995363352933, abs=1e-9)
    v, _ = cue_strike(PHYS, 5.0, 90.0, -0.35, 0.0)
    assert math.degrees(math.atan2(v[1], v[0])) - 90.0 == pytest.approx(1.414521921948463, abs=1e-9)


def test_slide_to_roll_time_and_rolling_stop():
    system = BallSystem(PHYS, {"cue": (W / 2, L / 4)})
    system.strike(2.0, 90.0, 0.0, 0.0)
    result = system.simulate(record=True)
    assert result.times[1] == pytest.approx(0.44807566623904066, rel=1e-9)  # reference first transition
    assert system.s[0] == STATIONARY and not result.truncated
    assert np.allclose(system.v, 0.0)


def _cue_advance_after_contact(b: float) -> float:
    start = BallSystem(PHYS, {"cue": CUE, "1": OBJ})
    system = start.copy()
    system.strike(2.0, PHI, 0.0, b)
    result = system.simulate(record=True)
    hit = next(e for e in result.events if e.kind == "ball_ball")
    p0, p1 = (result.positions_at(start, t)["cue"] for t in (hit.t, hit.t + 0.4))
    d = (math.cos(math.radians(PHI)), math.sin(math.radians(PHI)))
    assert "1" in {b for b, _, _ in result.pocketed}  # the straight-in shot pots the 1 whatever the spin row
    return (p1[0] - p0[0]) * d[0] + (p1[1] - p0[1]) * d[1]


def test_follow_goes_on_and_draw_comes_back_after_contact():
    follow, stun, draw = (_cue_advance_after_contact(b) for b in (0.5, 0.0, -0.5))
    assert follow > stun > 0 > draw


def test_side_spin_misses_the_straight_in_pot():
    """Reference: in the straight-in corner layout only the a = 0 options pot the 1 (squirt)."""
    potted = {}
    for a in (0.5, 0.0, -0.5):
        system = BallSystem(PHYS, {"cue": CUE, "1": OBJ})
        system.strike(2.0, PHI, a, 0.0)
        potted[a] = "1" in {b for b, _, _ in system.simulate().pocketed}
    assert potted == {0.5: False, 0.0: True, -0.5: False}


def test_side_spin_changes_the_cushion_rebound():
    """Left english (a > 0) comes off a square-on rail towards the shooter's left, right english to the right."""
    rebound = {}
    for a in (0.5, 0.0, -0.5):
        system = BallSystem(PHYS, {"cue": (W / 2, L / 4)})
        system.strike(2.0, 90.0, a, 0.0)
        result = system.simulate(record=True)
        k = next(i for i, e in enumerate(result.events) if e.kind == "ball_cushion")
        rebound[a] = result.states[result.times.index(result.events[k].t)][1][0, 0]
    assert rebound[0.5] < -0.1 and abs(rebound[0.0]) < 1e-9 and rebound[-0.5] > 0.1


def test_ball_ball_collision_conserves_momentum_and_loses_energy():
    v0, w0 = np.array([2.0, 0.3]), np.array([5.0, -3.0, 40.0])
    v1, w1, v2, w2 = resolve_ball_ball(PHYS, v0, w0, np.zeros(2), np.zeros(3), np.array([1.0, 0.0]))
    assert v1 + v2 == pytest.approx(v0, abs=1e-12)
    m, R = PHYS.ball.m, PHYS.ball.R
    energy = lambda v, w: 0.5 * m * (v @ v) + 0.5 * 0.4 * m * R * R * (w @ w)  # noqa: E731
    assert energy(v1, w1) + energy(v2, w2) < energy(v0, w0)


def test_cushion_restitution_and_friction_limits():
    v_t, v_n = stronge_compliant(0.0, -2.0, PHYS.ball.f_c, PHYS.ball.e_c, PHYS.omega_ratio)
    assert v_n == pytest.approx(2.0 * PHYS.ball.e_c) and v_t == pytest.approx(0.0, abs=1e-12)
    v_t, _ = stronge_compliant(-5.0, -1.0, PHYS.ball.f_c, PHYS.ball.e_c, PHYS.omega_ratio)  # gross slip
    assert v_t == pytest.approx(-5.0 + PHYS.ball.f_c * 3.5 * (1 + PHYS.ball.e_c))


def test_ball_rolled_at_a_corner_pocket_is_pocketed_and_leaves_the_table():
    system = BallSystem(PHYS, {"cue": (0.3, 0.3)})
    system.strike(2.0, 225.0, 0.0, 0.0)
    result = system.simulate()
    assert result.pocketed[0][:2] == ("cue", "lb")
    assert system.s[0] == POCKETED and system.positions() == {}
