"""The DeepPHY codec: tolerant text parsing, the JSON form, clear errors, MOCK's untried options."""

import numpy as np
import pytest

from icprl_core.models import HistoryEntry
from icprl_core.protocols import ActionCodec, InvalidAction
from icprl_envs_pool.codec import PoolCodec, PoolShot

CODEC = PoolCodec()


def test_is_an_action_codec_with_27_options_in_deepphy_order():
    assert isinstance(CODEC, ActionCodec)
    options = CODEC.actions()
    assert len(options) == 27 and len(set(options)) == 27
    assert CODEC.format(options[0]) == "Speed: Low, Strikespot: Top Left Spin"
    assert options[0] == PoolShot(V0=2.0, a=0.35, b=0.35)  # DeepPHY's diagonal offsets, pooltool's sign
    assert options[22] == PoolShot(V0=8.0, a=0.0, b=0.0)
    assert options[7] == PoolShot(V0=2.0, a=0.0, b=-0.5)


@pytest.mark.parametrize("text", [
    "Speed: Medium, Strikespot: Bottom Right Spin",
    "speed:medium,strikespot:bottom right",
    "  SPEED : Medium ,  Strikespot :  Bottom   Right Spin.  I think this draws the ball back.",
    "**Speed:** Medium\n**Strike-spot:** bottom_right spin",
])
def test_parse_is_tolerant_of_spacing_case_and_trailing_text(text):
    assert CODEC.parse(text) == CODEC.option("Medium", "Bottom", "Right")


def test_format_parse_roundtrip_for_every_option():
    for action in CODEC.actions():
        assert CODEC.parse(CODEC.format(action)) == action


def test_json_form_in_pooltool_conventions():
    shot = CODEC.parse('{"phi": 450, "V0": 3.5, "a": 0.2, "b": -0.1}')
    assert shot == PoolShot(V0=3.5, a=0.2, b=-0.1, phi=90.0)
    assert CODEC.parse(CODEC.format(shot)) == shot
    assert CODEC.parse('{"V0": 5, "a": 0, "b": 0}') == CODEC.option("Medium", "Middle", "Center")


@pytest.mark.parametrize("text, words", [
    ("Speed: Fast, Strikespot: Top Left Spin", "Speed"),
    ("Speed: Low", "Strikespot"),
    ("", "Speed"),
    ('{"V0": 5, "spin": 1}', "spin"),
    ('{"V0": 50}', "V0"),
    ('{"V0": 5, "a": 0.8, "b": 0.8}', "0.9"),
    ('{"V0": 5,', "JSON"),
])
def test_invalid_answers_raise_a_clear_error(text, words):
    with pytest.raises(InvalidAction, match=words):
        CODEC.parse(text)


def test_mock_draws_an_option_not_yet_tried_in_this_game():
    rng = np.random.default_rng(0)
    history = []
    for attempt in range(27):
        text = CODEC.mock(rng, history)
        assert text not in [h.action_text for h in history]
        history.append(HistoryEntry(attempt=attempt + 1, action_text=text, valid=True))
    assert len({h.action_text for h in history}) == 27
    assert CODEC.parse(CODEC.mock(rng, history)) in CODEC.actions()  # all tried: any option


def test_distance_and_neighbors():
    a, b = CODEC.option("Low", "Top", "Left"), CODEC.option("High", "Top", "Left")
    assert CODEC.distance(a, a) == 0.0 and CODEC.distance(a, b) == pytest.approx(6.0 / 9.0)
    near = CODEC.neighbors(CODEC.option("Medium", "Middle", "Center"), 12, np.random.default_rng(1))
    assert len(near) == 6 and all(CODEC.distance(n, CODEC.option("Medium", "Middle", "Center")) > 0 for n in near)
    assert len(CODEC.neighbors(a, 2, np.random.default_rng(1))) == 2


def test_half_radius_table_and_unknown_table():
    assert PoolCodec("half_radius").option("Low", "Top", "Left") == PoolShot(V0=2.0, a=0.5, b=0.5)
    with pytest.raises(ValueError):
        PoolCodec("quarter")
