"""pooltool's 9-ball rules, one test per rule, on shot records (and one on the real simulator)."""

from icprl_envs_pool.physics import BallSystem, Event, ShotResult, default_physics
from icprl_envs_pool.rules import judge, lowest_ball

RACK = ["cue", "1", "2", "3", "4", "5", "6", "7", "8", "9"]
LATER = ["cue", "3", "5", "9"]


def shot(*events):
    return ShotResult(events=[Event(t, kind, ball, other) for t, kind, ball, other in events])


def test_lowest_ball_is_by_number_not_text():
    assert lowest_ball(["cue", "9", "10", "3"]) == "3" and lowest_ball(["cue"]) is None


def test_break_is_legal_when_a_ball_is_pocketed():
    assert judge(shot((0.1, "ball_ball", "cue", "1"), (1.0, "ball_pocket", "6", "lb")), RACK, True).legal


def test_break_is_legal_when_four_object_balls_reach_a_cushion():
    cushions = [(0.5 + k, "ball_cushion", b, "9") for k, b in enumerate(["2", "3", "4", "5"])]
    assert judge(shot((0.1, "ball_ball", "cue", "1"), *cushions), RACK, True).legal


def test_break_with_three_cushioned_balls_and_nothing_down_is_a_foul():
    cushions = [(0.5, "ball_cushion", b, "9") for b in ["2", "3", "4"]] + [(0.6, "ball_cushion", "cue", "18")]
    verdict = judge(shot((0.1, "ball_ball", "cue", "1"), *cushions), RACK, True)
    assert not verdict.legal and verdict.reason == "4 rails must be contacted, or 1 ball potted"


def test_break_scratch_is_a_foul():
    verdict = judge(shot((0.1, "ball_ball", "cue", "1"), (1.0, "ball_pocket", "cue", "rt"),
                         (1.1, "ball_pocket", "2", "lt")), RACK, True)
    assert (verdict.legal, verdict.reason) == (False, "Cue ball in pocket!")


def test_no_ball_contacted_is_a_foul():
    verdict = judge(shot((0.3, "ball_cushion", "cue", "3")), LATER, False)
    assert (verdict.legal, verdict.reason) == (False, "No ball contacted")


def test_lowest_ball_must_be_hit_first():
    verdict = judge(shot((0.2, "ball_ball", "cue", "5"), (0.4, "ball_ball", "5", "3"),
                         (0.9, "ball_pocket", "9", "rc")), LATER, False)
    assert (verdict.legal, verdict.reason) == (False, "Lowest ball not hit first")


def test_cue_ball_in_pocket_is_a_foul():
    verdict = judge(shot((0.2, "ball_ball", "cue", "3"), (0.9, "ball_pocket", "cue", "rc")), LATER, False)
    assert (verdict.legal, verdict.reason) == (False, "Cue ball in pocket!")


def test_a_cushion_after_first_contact_or_a_pot_is_required():
    before = shot((0.1, "ball_cushion", "cue", "3"), (0.2, "ball_ball", "cue", "3"))
    verdict = judge(before, LATER, False)
    assert (verdict.legal, verdict.reason) == (False, "Cushion not contacted after first contact")
    assert judge(shot((0.2, "ball_ball", "cue", "3"), (0.5, "ball_cushion", "3", "12")), LATER, False).legal
    assert judge(shot((0.2, "ball_ball", "cue", "3"), (0.5, "ball_pocket", "3", "rt")), LATER, False).legal


def test_rules_on_a_simulated_straight_in_pot():
    system = BallSystem(default_physics(), {"cue": (0.38209324112129023, 1.0924506418327813), "1": (0.7, 1.55)})
    system.strike(2.0, 55.20830338479671, 0.0, 0.0)
    assert judge(system.simulate(), ["cue", "1"], False).legal
