"""The JSON level format: hand-written files load, bad ones are refused with a message, the task set file loads."""

import gzip
import json

import pytest
from pydantic import ValidationError

from icprl_core.tasks import TaskFileError, UnknownSplit
from icprl_envs_cutrope.env import CutRopeEnv
from icprl_envs_cutrope.levels import Level
from icprl_envs_cutrope.tasks import read_task_set, round_robin

BASE = {"id": "x-1", "candy": {"x": 160, "y": 200}, "om_nom": {"x": 160, "y": 420}, "pins": [{"x": 160, "y": 100}]}


def test_a_minimal_level_loads_with_a_taut_rope():
    level = Level.model_validate(BASE)
    assert level.rope_length(0) == pytest.approx(100)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"pins": [{"x": 160, "y": 100, "length": 50}]}, "shorter than its span"),
        ({"pins": []}, "at least one pin"),
        ({"candy": {"x": 160, "y": 200, "z": 1}}, "Extra inputs"),
        ({"candy": {"x": 1e6, "y": 200}}, "less than or equal"),
        ({"active_pins": [{"x": 10, "y": 10, "radius": 5}]}, "greater than 10"),
        ({"id": "../../etc"}, "String should match pattern"),
        ({"om_nom": {"x": "left", "y": 3}}, "valid number"),
    ],
)
def test_bad_levels_are_refused(change, message):
    with pytest.raises(ValidationError, match=message):
        Level.model_validate({**BASE, **change})


def test_a_level_file_and_a_gzipped_task_set_load(tmp_path):
    single = tmp_path / "one.json"
    single.write_text(json.dumps(BASE))
    env = CutRopeEnv(task_file=single)
    assert env.task_ids() == ["x-1"]
    env.reset(options={"task_id": "x-1"})
    _, reward, terminated, _, _ = env.step("[cut_pin(id=1)]")
    assert reward == 1.0 and terminated  # straight down into Om Nom's mouth
    many = tmp_path / "set.json.gz"
    levels = [{**BASE, "id": f"b{b}-{n}", "box": b} for b in (1, 2) for n in (1, 2)]
    many.write_bytes(gzip.compress(json.dumps({"levels": levels}).encode()))
    assert read_task_set(many).levels[3].id == "b2-2"
    assert CutRopeEnv(task_file=many).task_ids() == ["b1-1", "b2-1", "b1-2", "b2-2"]
    with pytest.raises(UnknownSplit, match="its splits: test$"):
        env.task_ids("train")  # a file without train levels has no train split


def test_a_task_set_file_with_train_levels_and_solutions(tmp_path):
    path = tmp_path / "set.json"
    path.write_text(json.dumps({
        "levels": [BASE], "train_levels": [{**BASE, "id": "t-1"}],
        "solutions": [{"level_id": "t-1", "actions": ["[cut_pin(id=1)]"]}],
    }))
    env = CutRopeEnv(task_file=path)
    assert (env.task_ids("test"), env.task_ids("train")) == (["x-1"], ["t-1"])
    assert env.solutions("t-1") == [("[cut_pin(id=1)]",)] and env.solutions("x-1") == []


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "does not exist"),
        ("{not json", "not valid JSON"),
        ("[" * 200_000 + "]" * 200_000, "nested too deeply"),
        (json.dumps({**BASE, "pins": [{"x": 160, "y": 100, "length": 50}]}), "shorter than its span"),
        (json.dumps({"levels": [{**BASE, "candy": {"x": 1e6, "y": 200}}]}), "levels.0.candy.x: Input should be"),
        (json.dumps({"levels": [BASE, BASE]}), "two levels have the id 'x-1'"),
        (json.dumps({"levels": [BASE], "train_levels": [BASE]}), "two levels have the id 'x-1'"),
        (json.dumps({"levels": [BASE], "solutions": [{"level_id": "y", "actions": []}]}), "names the level 'y'"),
        (json.dumps([1, 2]), "valid dictionary"),
    ],
)
def test_a_bad_task_file_is_one_line_naming_the_file(tmp_path, content, message):
    path = tmp_path / "levels.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(TaskFileError) as error:
        CutRopeEnv(task_file=path)
    assert str(path) in str(error.value) and message in str(error.value) and "\n" not in str(error.value)


def test_round_robin_interleaves_uneven_boxes():
    levels = [Level.model_validate({**BASE, "id": f"b{b}-{n}", "box": b}) for b, n in ((1, 1), (1, 2), (1, 3), (2, 1))]
    assert [lv.id for lv in round_robin(levels)] == ["b1-1", "b2-1", "b1-2", "b1-3"]
