"""Untrusted JSON: an answer's JSON form parsed, never evaluated, every failure one clear InvalidAction; and the
guard that keeps any untrusted JSON from recursing deep."""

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


def test_untrusted_json_refuses_deep_brackets_before_decoding():
    """json.loads would decode 300 levels; the guard refuses them first, so no decoder recurses near the limit."""
    from icprl_core.validation import MAX_JSON_DEPTH, TooDeep, bracket_depth, untrusted_json

    deep = "[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1)
    with pytest.raises(TooDeep, match=f"{MAX_JSON_DEPTH + 1} brackets deep; at most {MAX_JSON_DEPTH}"):
        untrusted_json(deep)
    assert untrusted_json(deep[1:-1].encode()) is not None  # bytes too, and the limit itself is allowed
    assert [bracket_depth(t) for t in ("", "1", '{"a": [1, [2]]}', '"[[["', b"[]" * 3_000_000)] == [0, 0, 3, 3, 1]
    with pytest.raises(TooDeep):  # an upper bound: brackets quoted in a string count too
        untrusted_json('{"a": "' + "[" * (MAX_JSON_DEPTH + 1) + '"}')


def test_an_option_value_is_json_where_it_decodes_and_else_its_own_text():
    """Command-line options are untrusted text too: what JSON cannot decode safely is kept as the text it is."""
    from icprl_core.cli import parse_assignments

    deep, huge = "[" * 100_000 + "]" * 100_000, "9" * 5000
    assert parse_assignments(("a=2", "b=[1, 2]", "c=all", f"d={deep}", f"e={huge}"), "--policy-option") == {
        "a": 2, "b": [1, 2], "c": "all", "d": deep, "e": huge}
