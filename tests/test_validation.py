"""What an untrusted file or answer that pydantic refused is told: one line, the first problem and where it is."""

import pytest
from pydantic import BaseModel, ValidationError, model_validator

from icprl_core.validation import first_error, one_line


class Inner(BaseModel):
    size: int


class Outer(BaseModel):
    name: str
    items: list[Inner]

    @model_validator(mode="after")
    def _some(self):
        if not self.items:
            raise ValueError("at least one item,\n  please")
        return self


def refusal(data) -> str:
    with pytest.raises(ValidationError) as caught:
        Outer.model_validate(data)
    return first_error(caught.value)


def test_the_first_problem_says_where_it_is_and_how_many_more_there_are():
    assert refusal({"name": "a", "items": [{"size": 1}, {"size": "x"}]}) == (
        "items.1.size: Input should be a valid integer, unable to parse string as an integer")
    assert refusal({"items": [{"size": "x"}]}) == "name: Field required (and 1 more)"


def test_a_validator_s_own_message_reads_without_pydantic_s_prefix_on_one_line():
    assert refusal({"name": "a", "items": []}) == "at least one item, please"


def test_any_other_error_is_its_first_line():
    with pytest.raises(ValidationError) as caught:
        Outer.model_validate({"name": "a", "items": []})
    assert one_line(caught.value) == "at least one item, please"
    assert one_line(ValueError("first\nsecond")) == "first"
    assert one_line(KeyError("tasks")) == "'tasks'" and one_line(TypeError()) == "TypeError"
