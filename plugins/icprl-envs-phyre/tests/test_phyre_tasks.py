"""Task files and splits: reference schema loading, solving plays, the one-line errors of a bad file, split shares
and round-robin order."""

import gzip
import json
from pathlib import Path

import pytest

from icprl_core.tasks import TaskFileError, UnknownSplit
from icprl_core.testing import reference_path
from icprl_envs_phyre.phyre.codec import PhyreCodec
from icprl_envs_phyre.phyre.env import PhyreEnv
from icprl_envs_phyre.phyre.tasks import load_task_file, parse_tasks, split_ids, task_set

SCENES = Path(__file__).parent / "data" / "phyre" / "ball_tasks_first.json.gz"  # see data/phyre/README.md
FULL = reference_path("phyre", "ball_tasks_dev.json.gz")
needs_full = pytest.mark.skipif(FULL is None, reason="the full PHYRE dev file (shared/reference/phyre) is not here")


@pytest.fixture(scope="module")
def raw():
    return json.load(gzip.open(SCENES, "rt"))


@pytest.fixture(scope="module")
def scenes():
    return load_task_file(SCENES)


def test_reference_scenes_load_with_their_stable_solutions(raw, scenes):
    assert [t.task_id for t in scenes] == [item["task_id"] for item in raw] and len(scenes) == 25
    for item, task in zip(raw, scenes):
        assert task.solutions == [tuple(s) for s in item["reference"]["stable_solutions"]] and task.solutions


def test_reference_plays_are_canonical_ball_texts_that_solve(scenes):
    index, by_id = task_set(SCENES)
    codec, env = PhyreCodec(), PhyreEnv(task_file=SCENES, record_keyframes=False)
    for task_id in ("00000:000", "00013:011"):
        plays = index.solutions(task_id)
        assert plays and len(plays) <= len(by_id[task_id].solutions)
        for (text,) in plays:
            assert codec.format(codec.parse(text)) == text and text.startswith('{"x": ')
            env.reset(options={"task_id": task_id})
            assert env.step(text)[4]["solved"], (task_id, text)


def test_a_recorded_solution_our_engine_does_not_solve_is_left_out(raw, tmp_path):
    item = json.loads(json.dumps(raw[0]))
    good = item["reference"]["stable_solutions"][0]
    item["reference"]["stable_solutions"] = [[0.1, 0.9, 0.0], good]  # a small ball dropped in a far corner
    path = tmp_path / "one.json"
    path.write_text(json.dumps([item]))
    index, _ = task_set(path)
    assert index.solutions(item["task_id"]) == [(PhyreCodec().format(PhyreCodec().parse(json.dumps(
        dict(zip("xyr", good))))),)]  # fmt: skip


def test_splits_partition_by_template(scenes):
    test, train = split_ids(scenes, "test"), split_ids(scenes, "train")
    within, cross = split_ids(scenes, "within-test"), split_ids(scenes, "cross-test")
    assert within == []  # 20% of one task per template rounds to none
    assert len({t[:5] for t in cross}) == 5 and set(test) == set(within) | set(cross)
    assert not set(train) & set(test) and set(train) | set(test) == {t.task_id for t in scenes}
    assert split_ids(scenes, "all") == sorted(t.task_id for t in scenes)  # one task per template: round-robin


def test_folds_hold_out_different_templates(scenes):
    cross0 = {t[:5] for t in split_ids(scenes, "cross-test", 0)}
    cross1 = {t[:5] for t in split_ids(scenes, "cross-test", 1)}
    assert len(cross0) == 5 and not cross0 & cross1
    with pytest.raises(UnknownSplit, match="phyre has no split 'dev'"):
        split_ids(scenes, "dev")
    with pytest.raises(ValueError, match="fold must be in 0..4"):
        task_set(SCENES, fold=5)


@needs_full
def test_the_full_dev_file_splits_as_published():
    tasks = load_task_file(FULL)
    assert len(tasks) == 1250 and all(task.solutions for task in tasks)
    index, _ = task_set(FULL)
    sizes = {split: len(index.ids(split)) for split in index.splits}
    assert sizes == {"train": 800, "test": 450, "within-test": 250, "cross-test": 250, "all": 1250}
    assert {t[:5] for t in index.ids("test")[:25]} == {t.template for t in tasks}  # round-robin over templates


def test_malformed_tasks_are_refused_in_one_line(raw):
    with pytest.raises(ValueError, match="unique"):
        parse_tasks([raw[0], raw[0]])
    bad_goal = {**raw[0], "goal": {"body_a": 4, "body_b": 400, "relation": "touching"}}
    with pytest.raises(ValueError, match=r"^task 0 \('00000:000'\): goal bodies 4, 400") as goal:
        parse_tasks([bad_goal])
    assert "\n" not in str(goal.value)
    clockwise = json.loads(json.dumps(raw[0]))
    clockwise["scene"]["bodies"][0]["shapes"][0]["polygon"].reverse()
    with pytest.raises(ValueError, match="task 0 .*counter-clockwise"):
        parse_tasks([clockwise])
    with pytest.raises(ValueError, match=r"task 1 .*solutions\.0\.0: Input should be less than or equal to 1"):
        parse_tasks([raw[0], {**raw[1], "solutions": [[5.0, 0.5, 0.5]]}])
    with pytest.raises(ValueError, match="task 0 is not a JSON object"):
        parse_tasks([[raw[0]]])
    with pytest.raises(ValueError, match="JSON list"):
        parse_tasks({"tasks": raw})


@pytest.mark.parametrize(
    "content, says",
    [
        (None, "does not exist"),
        ("not json", "not valid JSON"),
        ("[" * 200_000 + "]" * 200_000, "nested too deeply"),
        ('[{"task_id": "00000:000"}]', "task 0 ('00000:000'): template: Field required"),
        ('{"tasks": []}', "a task file holds a JSON list"),
    ],
    ids=["missing", "not-json", "deep-nesting", "invalid-task", "not-a-list"],
)
def test_a_bad_task_file_is_one_line_naming_the_file(tmp_path, content, says):
    path = tmp_path / "tasks.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(TaskFileError) as error:
        PhyreEnv(task_file=path)
    message = str(error.value)
    assert str(path) in message and says in message and "\n" not in message
