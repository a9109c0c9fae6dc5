"""The solver and the generator's filter: found solutions replay to success; trivial levels are refused."""

import math

import numpy as np

from icprl_envs_kinetix.build_tasks import BLUE, FIXED, GREEN, MAX_RANDOM_RATE, LevelBuilder, try_candidate
from icprl_envs_kinetix.codec import codec_for_level
from icprl_envs_kinetix.physics import EVENT_GOAL
from icprl_envs_kinetix.solver import beam_search, random_rollouts, replay


def rocket_level():
    """A green box on the floor with an upward thruster, a blue bar above it: solved only by firing."""
    b = LevelBuilder()
    box = b.box(2.5, 0.6, 0.4, 0.4, role=GREEN)
    b.thruster(box, math.pi / 2, 2.0 * 0.16 * 9.81 / 10.0)  # twice gravity
    b.box(2.5, 2.0, 1.0, 0.1, role=BLUE, fixed=FIXED)
    return b.level()


def test_beam_search_finds_a_solution_that_replays():
    level = rocket_level()
    codec = codec_for_level(level)
    assert replay(level, []).event != EVENT_GOAL
    solution = beam_search(level, codec, width=2)
    assert solution is not None
    assert replay(level, solution).event == EVENT_GOAL


def test_generator_refuses_a_level_that_doing_nothing_solves(blue_drop):
    # blue_drop has no controls: the green ball falls onto blue by itself
    assert replay(blue_drop, []).event == EVENT_GOAL
    assert try_candidate(blue_drop, seed=0) is None


def test_generator_refuses_a_level_that_random_play_wins_too_often():
    level = rocket_level()
    rollouts = random_rollouts(level, codec_for_level(level), np.random.default_rng(0), 12)
    assert sum(r.event == EVENT_GOAL for _, r in rollouts) > MAX_RANDOM_RATE * 12
    assert try_candidate(level, seed=0) is None
