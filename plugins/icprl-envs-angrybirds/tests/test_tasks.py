"""Task files: Science Birds levels and the package's own JSON task sets load; a bad file is one line naming it."""

import gzip
import json
import re

import pytest

import icprl_core
from icprl_core.tasks import TaskFileError
from icprl_envs_angrybirds.env import AngryBirdsEnv
from icprl_envs_angrybirds.tasks import packaged_tasks, read_task_file

LEVEL_XML = ('<?xml version="1.0" encoding="utf-16"?>\n<Level width="1">\n<Camera x="0" y="-1" minWidth="15" '
             'maxWidth="17.5">\n<Birds>\n<Bird type="BirdRed"/>\n<Bird type="BirdRed"/>\n</Birds>\n'
             '<Slingshot x="-6" y="-2.5">\n<GameObjects>\n{}\n</GameObjects>\n</Level>\n')
PIG = '<Pig type="BasicSmall" material="" x="2" y="-3.277" rotation="0" />'


def _write(path, text):
    path.write_text(text)
    return path


def _subset(ids, splits):
    data = packaged_tasks().model_dump(mode="json")
    return {"levels": {i: data["levels"][i] for i in ids}, "splits": splits,
            "solutions": {i: data["solutions"][i] for i in ids}}


def test_a_json_task_set_plays_like_the_packaged_one(tmp_path):
    path = tmp_path / "mine.json.gz"
    path.write_bytes(gzip.compress(json.dumps(_subset(["1-03", "2-05"], {"test": ["2-05", "1-03"]})).encode()))
    env = icprl_core.make("angrybirds", task_file=str(path), record_keyframes=False)
    assert env.task_ids() == ["2-05", "1-03"]
    assert env.solutions("1-03") == AngryBirdsEnv(record_keyframes=False).solutions("1-03")
    env.reset(options={"task_id": "1-03"})
    for text in env.solutions("1-03")[0]:
        info = env.step(text)[4]
    assert info["solved"]


def test_science_birds_files_and_task_sets_combine(tmp_path):
    xml = _write(tmp_path / "open.xml", LEVEL_XML.format(PIG))
    sets = _write(tmp_path / "two.json", json.dumps(_subset(["1-01"], {"test": ["1-01"], "train": ["1-01"]})))
    data = read_task_file([xml, sets])
    assert data.splits == {"test": ["open", "1-01"], "train": ["1-01"]}
    assert data.levels["open"].birds == ("BirdRed", "BirdRed") and "open" not in data.solutions


@pytest.mark.parametrize("name, text, message", [
    ("gone.xml", None, "level file {path} does not exist"),
    ("gone.json", None, "task file {path} does not exist"),
    ("bad.json", "{levels: 1}", "task file {path}: not valid JSON"),
    ("deep.json", "[" * 200_000 + "]" * 200_000, "task file {path}: JSON nested too deeply"),
    ("nan.json", '{"levels": NaN}', "task file {path}: NaN is not a number"),
    ("list.json", "[1, 2]", "task file {path}: Input should be a valid dictionary"),
    ("nosplit.json", json.dumps(_subset(["1-01"], {"train": ["1-01"]})), "task file {path}: .*needs a 'test' split"),
    ("stray.json", json.dumps(_subset(["1-01"], {"test": ["1-01", "1-02"]})),
     "task file {path}: .*split 'test' names '1-02'"),
    ("shot.json", json.dumps({**_subset(["1-01"], {"test": ["1-01"]}),
                              "solutions": {"1-01": [{"angle": 120, "power": 0.5}]}}),
     r"task file {path}: solutions.1-01.0.angle: Input should be less than or equal to 90"),
    ("block.xml", LEVEL_XML.format('<Block type="Cube" material="wood" x="1" y="1"/>'),
     "level file {path}: Block #1: unknown block type 'Cube'"),
    ("nopig.xml", LEVEL_XML.format(PIG).replace("<Slingshot", "<Sling"), "level file {path}: no <Slingshot>"),
])
def test_a_bad_task_file_is_one_line_naming_it(tmp_path, name, text, message):
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    with pytest.raises(TaskFileError) as caught:
        AngryBirdsEnv(task_file=path)
    line = str(caught.value)
    assert "\n" not in line
    assert re.match(message.format(path=re.escape(str(path))), line), line


def test_ids_must_be_unique_across_files_and_a_list_must_name_files(tmp_path):
    first = _write(tmp_path / "a.json", json.dumps(_subset(["1-01"], {"test": ["1-01"]})))
    second = _write(tmp_path / "b.json", json.dumps(_subset(["1-01"], {"test": ["1-01"]})))
    with pytest.raises(TaskFileError, match=f"task file {second}: level '1-01' is already in an earlier file"):
        read_task_file([first, second])
    with pytest.raises(TaskFileError, match="names no files"):
        read_task_file([])
    with pytest.raises(TaskFileError, match="3 is not a file name"):
        read_task_file([first, 3])
