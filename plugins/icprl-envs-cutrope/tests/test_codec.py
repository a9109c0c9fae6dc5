"""The codec: DeepPHY's bracketed calls and the JSON form parsed (never evaluated), checked against the live scene."""

import re

import numpy as np
import pytest

from icprl_core.protocols import ActionCodec, InvalidAction
from icprl_envs_cutrope.codec import CutRopeAction, CutRopeCodec, SceneView

SCENE = SceneView(
    pins=(1, 3), active_pins=(), bubbles=(2,), air_cushions=(1,), counts=(3, 1, 2, 1), unused_active_pins=(1,),
    reasons=(("cut_pin", 2, "was already cut"), ("cut_active_pin", 1, "has no rope yet"),
             ("pop_bubble", 1, "was already popped")),
)


@pytest.fixture
def codec():
    return CutRopeCodec(lambda: SCENE)


def test_it_is_an_action_codec(codec):
    assert isinstance(codec, ActionCodec)
    assert "[cut_pin(id=3)]" in codec.instructions


@pytest.mark.parametrize(
    "text, canonical",
    [
        ("[cut_pin(id=3)]", "[cut_pin(id=3)]"),
        ("I will cut it: [ cut_pin( id = 1 ) ] now", "[cut_pin(id=1)]"),
        ("[pop_bubble(id=2)]", "[pop_bubble(id=2)]"),
        ("[tap_air_cushion(id=1, times=2)]", "[tap_air_cushion(id=1, times=2)]"),
        ("[tap_air_cushion(times=5, id=1)]", "[tap_air_cushion(id=1, times=5)]"),
        ("[tap_air_cushion(id=1)]", "[tap_air_cushion(id=1, times=1)]"),
        ("[sleep(seconds=0.5)]", "[sleep(seconds=0.5)]"),
        ("sleep(seconds=2)", "[sleep(seconds=2)]"),
        ('{"name": "cut_pin", "id": 3}', "[cut_pin(id=3)]"),
        ('{"name": "sleep", "seconds": 1.25}', "[sleep(seconds=1.2)]"),
    ],
)
def test_parse_and_format(codec, text, canonical):
    action = codec.parse(text)
    assert codec.format(action) == canonical
    assert codec.parse(codec.format(action)) == action


@pytest.mark.parametrize(
    "text, message",
    [
        ("cut the left rope", "no action found"),
        ("[cut_pin(id=1)] [cut_pin(id=3)]", "one action per step"),
        ("[jump(id=1)]", "unknown action 'jump'"),
        ("[cut_pin(id=__import__('os'))]", "no action found"),
        ("[cut_pin(id=os.getcwd)]", "bad argument"),
        ("[cut_pin(pin=1)]", "unknown argument 'pin'"),
        ("[cut_pin(id=1, id=3)]", "given twice"),
        ("[cut_pin(id=1.5)]", "whole number"),
        ("[cut_pin()]", "takes an id"),
        ("[cut_pin(id=1, times=2)]", "takes only an id"),
        ("[tap_air_cushion(id=1, times=6)]", "times must be between 1 and 5"),
        ("[sleep(seconds=0)]", "between 0.1 and 5.0"),
        ("[sleep(id=1)]", "sleep takes exactly one argument"),
        ("[cut_pin(id=0)]", "ids start at 1"),
        ('{"name": "cut_pin", "id": 1', "not valid JSON"),
        ('{"name": "cut_pin", "id": 1, "angle": 3}', "Extra inputs"),
        ("[cut_pin(id=7)]", "there is no Pin 7 in this level (it has ids 1 to 3)"),
        ("[tap_air_cushion(id=2)]", "there is no Air Cushion 2"),
        ("[cut_pin(id=2)]", "Pin 2 was already cut"),
        ("[cut_active_pin(id=1)]", "Active Pin 1 has no rope yet"),
        ("[pop_bubble(id=1)]", "Bubble 1 was already popped"),
    ],
)
def test_invalid_actions_say_what_is_wrong(codec, text, message):
    with pytest.raises(InvalidAction, match=re.escape(message)):
        codec.parse(text)


def test_unbound_codec_checks_syntax_only():
    codec = CutRopeCodec()
    assert codec.parse("[cut_pin(id=7)]") == CutRopeAction(name="cut_pin", id=7)


def test_actions_are_what_the_scene_allows(codec):
    texts = [codec.format(a) for a in codec.actions()]
    assert texts[:3] == ["[cut_pin(id=1)]", "[cut_pin(id=3)]", "[pop_bubble(id=2)]"]
    assert sum(t.startswith("[tap_air_cushion(id=1") for t in texts) == 5
    assert [t for t in texts if t.startswith("[sleep")] == ["[sleep(seconds=0.5)]", "[sleep(seconds=1)]",
                                                           "[sleep(seconds=2)]"]
    rng = np.random.default_rng(0)
    assert all(codec.sample(rng) in codec.actions() for _ in range(20))


def test_neighbors_and_distance(codec):
    rng = np.random.default_rng(0)
    tap = CutRopeAction(name="tap_air_cushion", id=1, times=3)
    assert sorted(a.times for a in codec.neighbors(tap, 12, rng)) == [1, 2, 4, 5]
    assert len(codec.neighbors(tap, 2, rng)) == 2
    assert [a.id for a in codec.neighbors(CutRopeAction(name="cut_pin", id=1), 12, rng)] == [3]
    sleeps = codec.neighbors(CutRopeAction(name="sleep", seconds=0.5), 12, rng)
    assert sorted(a.seconds for a in sleeps) == [1.0, 1.5]
    assert codec.distance(tap, tap) == 0.0
    assert codec.distance(tap, CutRopeAction(name="tap_air_cushion", id=1, times=5)) == 0.5
    assert codec.distance(tap, CutRopeAction(name="cut_pin", id=1)) == 1.0
    assert codec.distance(CutRopeAction(name="cut_pin", id=1), CutRopeAction(name="cut_pin", id=3)) == 1.0


def test_mock_chooses_uniformly_among_what_is_left(codec):
    rng = np.random.default_rng(1)
    answers = [codec.mock(rng, []) for _ in range(600)]
    kinds = {a.split("(")[0] + "(id=" + a.split("id=")[1][0] for a in answers}
    # unused pins 1 and 3, the uncut active pin 1, air cushion 1 and present bubble 2; never a sleep
    assert kinds == {"[cut_pin(id=1", "[cut_pin(id=3", "[cut_active_pin(id=1", "[tap_air_cushion(id=1",
                     "[pop_bubble(id=2"}
    assert 90 < sum(a.startswith("[pop_bubble") for a in answers) < 150
    assert {a for a in answers if a.startswith("[tap")} == {f"[tap_air_cushion(id=1, times={t})]" for t in range(1, 6)}
    empty = CutRopeCodec(lambda: SceneView())
    assert empty.mock(rng, []) == "[sleep(seconds=1)]"


def test_mock_documents_the_share_of_its_answers_that_do_not_parse(codec):
    """Active pin 1 has no rope yet: one of MOCK's five choices, an answer the scene refuses."""
    assert codec.mock_invalid_share == pytest.approx(1 / 5)
    rng = np.random.default_rng(2)
    answers = [codec.mock(rng, []) for _ in range(1000)]
    refused = 0
    for answer in answers:
        try:
            codec.parse(answer)
        except InvalidAction:
            refused += 1
    assert refused / len(answers) == pytest.approx(1 / 5, abs=0.04)
    assert CutRopeCodec(lambda: SceneView()).mock_invalid_share == 0.0
