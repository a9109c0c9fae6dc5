"""The JSON form of an answer: parsed, never evaluated, and every failure one clear InvalidAction."""

import pytest

from icprl_core import InvalidAction, json_object


def test_an_object_comes_back_as_a_dict():
    assert json_object('{"angle": 30, "power": 2}', "with angle and power") == {"angle": 30, "power": 2}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"angle": 30', "not valid JSON: Expecting"),
        ('{"angle": NaN}', "NaN is not a finite number"),
        ('{"angle": -Infinity}', "-Infinity is not a finite number"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ('{"angle": ' + "9" * 5000 + "}", "not valid JSON: Exceeds the limit"),
        ("[30, 2]", "the JSON form is an object with angle and power"),
        ('"__import__(\'os\')"', "the JSON form is an object"),
    ],
)
def test_what_is_not_an_object_says_why(text, message):
    with pytest.raises(InvalidAction, match=message.replace("(", r"\(").replace("[", r"\[")):
        json_object(text, "with angle and power")
