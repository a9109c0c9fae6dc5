"""Task files and splits: reference schema loading, validation failures, split sizes and round-robin order."""

import gzip
import json

import pytest
from pydantic import ValidationError

from icprl_envs_phyre.phyre.tasks import load_task_file, parse_tasks, split_ids

REFERENCE = "/work/shared/reference/phyre/ball_tasks_dev.json.gz"


@pytest.fixture(scope="module")
def reference():
    return load_task_file(REFERENCE)


def test_reference_file_loads_with_its_solutions(reference):
    assert len(reference) == 1250
    assert all(task.solutions for task in reference)


def test_splits_partition_by_template_and_share(reference):
    test, train = split_ids(reference, "test"), split_ids(reference, "train")
    within, cross = split_ids(reference, "within-test"), split_ids(reference, "cross-test")
    assert len(within) == 250 and len(cross) == 250  # 20% of 25 x 50, and 5 whole templates
    assert set(test) == set(within) | set(cross) and len(test) == len(set(test))
    assert not set(train) & set(test)
    assert set(train) | set(test) == {t.task_id for t in reference}
    assert {t[:5] for t in test[:25]} == {t.template for t in reference}  # round-robin over templates


def test_folds_hold_out_different_templates(reference):
    cross0 = {t[:5] for t in split_ids(reference, "cross-test", 0)}
    cross1 = {t[:5] for t in split_ids(reference, "cross-test", 1)}
    assert len(cross0) == 5 and not cross0 & cross1


def test_malformed_tasks_are_refused():
    raw = json.load(gzip.open(REFERENCE, "rt"))[:2]
    with pytest.raises(ValueError, match="unique"):
        parse_tasks([raw[0], raw[0]])
    bad_goal = {**raw[0], "goal": {"body_a": 4, "body_b": 400, "relation": "touching"}}
    with pytest.raises(ValidationError, match="goal bodies"):
        parse_tasks([bad_goal])
    clockwise = json.loads(json.dumps(raw[0]))
    clockwise["scene"]["bodies"][0]["shapes"][0]["polygon"].reverse()
    with pytest.raises(ValidationError, match="counter-clockwise"):
        parse_tasks([clockwise])
    with pytest.raises(ValueError, match="JSON list"):
        parse_tasks({"tasks": raw})
