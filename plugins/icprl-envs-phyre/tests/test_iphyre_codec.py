"""The I-PHYRE codec: DeepPHY's timed plans parsed as JSON, refused with clear reasons, and its action space."""

import json

import numpy as np
import pytest

from icprl_core.protocols import ActionCodec, InvalidAction
from icprl_envs_phyre.iphyre.codec import IPhyreCodec, IPhyrePlan
from icprl_envs_phyre.iphyre.game import Click
from icprl_envs_phyre.iphyre.solver import frame_time


@pytest.fixture
def codec():
    return IPhyreCodec(3)


def plan(*clicks):
    return IPhyrePlan(clicks=tuple(Click(time=t, index=i) for t, i in clicks))


def test_codec_satisfies_the_protocol(codec):
    assert isinstance(codec, ActionCodec)


def test_parses_fenced_bare_and_commented_plans_to_one_canonical_form(codec):
    fenced = 'I will do this:\n```json\n[{"time": 2.0, "index": 1}, // second\n {"time": 0.5, "index": 0}]\n```'
    bare = '[{"index": 0, "time": 0.5}, {"time": 2, "index": 1}]'
    prose = 'My plan is [{"time": 0.5, "index": 0}, {"time": 2.0, "index": 1}] because...'
    parsed = {codec.parse(t) for t in (fenced, bare, prose)}
    assert parsed == {plan((0.5, 0), (2.0, 1))}
    text = codec.format(parsed.pop())
    assert json.loads(text) == [{"time": 0.5, "index": 0}, {"time": 2.0, "index": 1}]
    assert codec.format(codec.parse(text)) == text


def test_times_are_kept_to_a_hundredth_of_a_second(codec):
    assert codec.parse('[{"time": 0.8917, "index": 2}]') == plan((0.89, 2))


def test_empty_plan_is_a_valid_do_nothing(codec):
    assert codec.parse("[]") == IPhyrePlan()
    assert codec.format(IPhyrePlan()) == "[]"


@pytest.mark.parametrize(
    "text, message",
    [
        ('[{"time": 1.0, "index": 3}]', "index 3 is out of range"),
        ('[{"time": 1.0, "index": -1}]', "index -1 is out of range"),
        ('[{"time": 15.5, "index": 0}]', "outside 0-15 s"),
        ('[{"time": -0.1, "index": 0}]', "outside 0-15 s"),
        ('[{"time": NaN, "index": 0}]', "not a number"),
        ('[{"time": "1", "index": 0}]', "time must be a number"),
        ('[{"time": 1.0, "index": 1.0}]', "index must be an integer"),
        ('[{"time": 1.0, "index": true}]', "index must be an integer"),
        ('[{"time": 1.0}]', 'exactly the keys "time" and "index"'),
        ('[{"time": 1.0, "index": 0, "x": 1}]', 'exactly the keys "time" and "index"'),
        ('[{"time": 1.0, "index": 0}, {"time": 2.0, "index": 0}]', "clicked twice"),
        ('{"time": 1.0, "index": 0}', "must be a JSON list"),
        ("Click block 0 at one second.", "no JSON plan found"),
        ('__import__("os").system("true")', "no JSON plan found"),
        ("[" * 9000, "longer than"),
        ("[" * 4000 + "]" * 4000, "nested too deeply"),
        ('[{"time": 1.0, "index": ' + "9" * 5000 + "}]", "cannot decode"),
        ("My plan: [" + "7" * 5000 + "]", "cannot decode"),
    ],
)
def test_malformed_plans_are_invalid_with_a_clear_message(codec, text, message):
    with pytest.raises(InvalidAction, match=message):
        codec.parse(text)


def test_mock_follows_deepphy_block_counts_and_time_range():
    codec = IPhyreCodec(5)
    rng = np.random.default_rng(0)
    for _ in range(200):
        clicks = codec.parse(codec.mock(rng, [])).clicks
        assert len(clicks) == 5  # ceil(0.9 * 5) = 5
        assert all(0.1 <= c.time <= 15.0 for c in clicks)
    ten = IPhyreCodec(10)
    sizes = {len(ten.parse(ten.mock(rng, [])).clicks) for _ in range(200)}
    assert sizes == {9, 10}


def test_sample_clicks_mid_frame_like_the_solvers_plans_and_covers_every_block(codec):
    """Curated failures come from `sample`, solutions from the solver (frame_time): the same time grid, so that a
    time's last digit does not give its label away."""
    rng = np.random.default_rng(1)
    seen, times = set(), set()
    for _ in range(100):
        sample = codec.sample(rng)
        times |= {c.time for c in sample.clicks}
        seen |= {c.index for c in sample.clicks}
    grid = {frame_time(frame, 10) for frame in range(1, 151)}
    assert times <= grid and len(times) > 50 and min(grid) == 0.05 and max(grid) == 14.95
    assert seen == {0, 1, 2}


def test_neighbors_shift_a_subset_by_half_or_whole_seconds_keeping_order(codec):
    base = plan((1.0, 0), (1.5, 2))
    rng = np.random.default_rng(2)
    everything = codec.neighbors(base, 1000, rng)
    assert len(everything) == len(set(everything)) and base not in everything
    for n in everything:
        assert [c.index for c in n.clicks] == [0, 2]
        shifts = [round(b.time - a.time, 2) for a, b in zip(base.clicks, n.clicks)]
        assert set(shifts) <= {0.0, -0.5, 0.5, -1.0, 1.0} and any(shifts)
        assert n.clicks[0].time <= n.clicks[1].time and all(0 <= c.time <= 15 for c in n.clicks)
    some = codec.neighbors(base, 5, rng)
    assert len(some) == 5 and set(some) <= set(everything)
    assert codec.neighbors(IPhyrePlan(), 12, rng) == []


def test_distance_is_a_normalised_metric_over_clicked_blocks(codec):
    a, b = plan((1.0, 0)), plan((2.5, 0))
    assert codec.distance(a, a) == 0.0
    assert codec.distance(a, b) == pytest.approx(1.5 / 15) == pytest.approx(codec.distance(b, a))
    assert codec.distance(a, plan((1.0, 1))) == 1.0
    assert codec.distance(IPhyrePlan(), IPhyrePlan()) == 0.0
    near = codec.neighbors(a, 1, np.random.default_rng(0))[0]
    assert codec.distance(a, near) < codec.epsilon


def test_long_plans_draw_their_neighbors_with_the_same_rules():
    codec = IPhyreCodec(10)
    base = plan(*[(1.0 + k, k) for k in range(10)])
    found = codec.neighbors(base, 12, np.random.default_rng(3))
    assert len(found) == 12 == len(set(found)) and base not in found
    for n in found:
        shifts = [round(b.time - a.time, 2) for a, b in zip(base.clicks, n.clicks)]
        assert set(shifts) <= {0.0, -0.5, 0.5, -1.0, 1.0} and any(shifts)
        assert [c.index for c in n.clicks] == list(range(10))
        assert all(a.time <= b.time for a, b in zip(n.clicks, n.clicks[1:]))
