"""The action codec: compact vectors, the full slot form, failure messages, the discretized space, DeepPHY's MOCK."""

import json

import numpy as np
import pytest

from icprl_core.protocols import ActionCodec, InvalidAction
from icprl_envs_kinetix.codec import KinetixAction, KinetixCodec


@pytest.fixture
def codec():
    # like m/h7_car_flip: one motor binding (slot 0), thrusters on slots 0 and 1
    return KinetixCodec([0], [0, 1], deepphy_counts=(2, 2))


def test_is_an_action_codec(codec):
    assert isinstance(codec, ActionCodec)


def test_parse_compact_vector_maps_entries_to_binding_slots():
    codec = KinetixCodec([1, 3], [1])
    action = codec.parse("[2, 1, 1]")
    assert action == KinetixAction(motors=(0, 2, 0, 1), thrusters=(0, 1))
    assert codec.format(action) == "[2, 1, 1]"


def test_parse_finds_the_vector_inside_reasoned_text(codec):
    assert codec.format(codec.parse('I will drive forward.\n```json\n[1, 0, 1]\n```')) == "[1, 0, 1]"
    assert codec.format(codec.parse('{"action": [2, 1, 0]}')) == "[2, 1, 0]"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[1, 0]", "expected 3 entries"),
        ("[1, 0, 0, 0]", "expected 3 entries"),
        ("[3, 0, 0]", "M1 must be one of 0, 1, 2"),
        ("[1, 2, 0]", "T1 must be one of 0, 1"),
        ("[1, 0, -1]", "T2 must be one of 0, 1"),
        ("[1.0, 0, 0]", "M1 must be one of"),
        ("[true, 0, 0]", "M1 must be one of"),
        ("forward please", "no JSON list found"),
        ('"[1, 0, 0]"', "expected a JSON list"),
        ('{"motors": [1, 0]}', "'motors' must be a list of 4"),
        ('{"wheels": [1]}', "unknown keys"),
    ],
)
def test_invalid_answers_say_what_is_wrong(codec, text, message):
    with pytest.raises(InvalidAction, match=message):
        codec.parse(text)


def test_full_slot_form_ignores_unused_slots_and_entries_past_the_sixth(codec):
    action = codec.parse(json.dumps({"motors": [1, 2, 2, 1], "thrusters": [0, 2, 1, 1]}))
    assert action == KinetixAction(motors=(1, 0, 0, 0), thrusters=(0, 1))
    assert codec.format(action) == "[1, 0, 1]"


def test_actions_enumerate_the_space_and_sample_stays_inside(codec):
    actions = codec.actions()
    assert len(actions) == 3 * 2 * 2 == len(set(actions))
    rng = np.random.default_rng(0)
    assert all(codec.sample(rng) in actions for _ in range(50))


def test_neighbors_differ_in_exactly_one_entry(codec):
    action = codec.parse("[1, 0, 1]")
    everyone = codec.neighbors(action, 100, np.random.default_rng(0))
    assert len(everyone) == 2 + 1 + 1
    assert all(codec.distance(action, n) == pytest.approx(1 / 3) for n in everyone)
    some = codec.neighbors(action, 2, np.random.default_rng(0))
    assert len(some) == 2 and set(some) <= set(everyone)


def test_distance_is_the_share_of_differing_entries(codec):
    a, b = codec.parse("[1, 0, 1]"), codec.parse("[2, 1, 1]")
    assert codec.distance(a, a) == 0.0
    assert codec.distance(a, b) == pytest.approx(2 / 3)


def test_mock_copies_deepphys_sampler_including_its_padding():
    # 6 motor_on joints and no thruster: 8 entries, of which Kinetix reads 0-3 as motors and 4-5 as thrusters
    codec = KinetixCodec([0, 1, 2, 3], [], deepphy_counts=(6, 0))
    text = codec.mock(np.random.default_rng(1), [])
    raw = json.loads(text)
    assert len(raw["motors"]) == 4 and len(raw["thrusters"]) == 4
    assert codec.parse(text).thrusters == (0, 0)
    expected = np.random.default_rng(1).integers(0, 3, size=6)
    assert raw["motors"] == [int(v) for v in expected[:4]]
