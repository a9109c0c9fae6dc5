"""The phyre codec: DeepPHY's text form, the JSON forms, ranges, neighbourhood, distance and MOCK."""

import numpy as np
import pytest

from icprl_core.protocols import ActionCodec, InvalidAction
from icprl_envs_phyre.phyre.codec import BallAction, CellAction, PhyreCodec

codec = PhyreCodec()


def test_is_an_action_codec():
    assert isinstance(codec, ActionCodec)


@pytest.mark.parametrize(
    "text",
    [
        "Cell: 12, Radius: 3",
        "cell:12 radius:3",
        "```\nCELL: 12, RADIUS: 3\n```",
        "I think the ball should go left.\n**Cell: 12, Radius: 3**",
        "Cell = 12; Radius = 3.0",
    ],
)
def test_parse_tolerates_case_spacing_fences_and_words(text):
    assert codec.parse(text) == CellAction(cell=12, radius=3)


def test_parse_takes_the_last_answer_after_reasoning():
    assert codec.parse("Cell: 3 would miss. Final answer: Cell: 40, Radius: 2") == CellAction(cell=40, radius=2)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("Cell: 65, Radius: 3", "cell 65 is out of range"),
        ("Cell: 0, Radius: 3", "cell 0 is out of range"),
        ("Cell: 5, Radius: 9", "radius 9 is out of range"),
        ("Cell: 5.5, Radius: 2", "whole number"),
        ("Cell: 5", "no radius"),
        ("Radius: 5", "no cell"),
        ("place it on the left", "no action found"),
        ('{"x": 1.2, "y": 0.5, "r": 0.1}', "x"),
        ('{"cell": 3}', "keys"),
    ],
)
def test_parse_rejects_with_a_message_that_says_what_was_wrong(text, fragment):
    with pytest.raises(InvalidAction, match=fragment):
        codec.parse(text)


def test_json_forms():
    assert codec.parse('{"x": 0.52, "y": 0.31, "r": 0.4}') == BallAction(x=0.52, y=0.31, r=0.4)
    assert codec.parse('```json\n{"cell": 7, "radius": 2}\n```') == CellAction(cell=7, radius=2)


def test_format_round_trips():
    for action in [CellAction(cell=64, radius=8), BallAction(x=0.1, y=0.2, r=0.3)]:
        assert codec.parse(codec.format(action)) == action


def test_deepphy_conversion():
    assert CellAction(cell=1, radius=1).normalized() == pytest.approx((0.0625, 0.9375, 0.0625))
    assert CellAction(cell=64, radius=8).normalized() == pytest.approx((0.9375, 0.0625, 1.0))
    assert CellAction(cell=10, radius=4).normalized() == pytest.approx((0.1875, 0.8125, 0.0625 + 3 / 7 * 0.9375))


def test_actions_cover_the_discrete_space_once():
    actions = codec.actions()
    assert len(actions) == 512 and len(set(actions)) == 512


def test_neighbors_are_the_12_action_perturbation_set():
    rng = np.random.default_rng(0)
    centre = CellAction(cell=28, radius=4)
    found = codec.neighbors(centre, 12, rng)
    assert len(set(found)) == 12 and centre not in found
    assert all(codec.distance(centre, n) <= np.hypot(0.125, 0.9375 / 7) + 1e-9 for n in found)
    assert len(codec.neighbors(centre, 5, rng)) == 5
    corner = codec.neighbors(CellAction(cell=1, radius=1), 12, rng)
    assert {(n.cell, n.radius) for n in corner} == {(2, 1), (2, 2), (9, 1), (9, 2)}


def test_distance_is_a_metric_in_normalized_space():
    a, b = CellAction(cell=1, radius=1), CellAction(cell=2, radius=1)
    assert codec.distance(a, a) == 0.0
    assert codec.distance(a, b) == pytest.approx(0.125)
    assert codec.distance(a, BallAction(x=0.0625, y=0.9375, r=0.0625)) == pytest.approx(0.0)


def test_mock_and_sample_are_uniform_over_the_grid():
    rng = np.random.default_rng(1)
    cells = [codec.parse(codec.mock(rng, [])).cell for _ in range(4000)]
    assert min(cells) == 1 and max(cells) == 64
    assert abs(np.mean(cells) - 32.5) < 1.5
