"""The packaged task set: schema, ids, splits, and a seeded sample re-simulated (the full check is a benchmark); read as
an index, each task validated on first use."""

import numpy as np
import pytest

from icprl_core.tasks import TaskFileError
from icprl_envs_phyre.phyre import tasks as tasks_module
from icprl_envs_phyre.phyre.codec import CellAction, PhyreCodec
from icprl_envs_phyre.phyre.env import PhyreEnv
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import SPLITS, packaged_table, packaged_tasks, split_ids, task_set
from icprl_envs_phyre.phyre.templates import TEMPLATES


@pytest.fixture(scope="module")
def tasks():
    return packaged_tasks()


def test_every_task_records_solutions_from_the_discrete_space(tasks):
    assert tasks
    for task in tasks:
        assert task.template in TEMPLATES
        assert task.solutions and len(task.solutions) == len(task.solving_actions)
        for (cell, radius), triple in zip(task.solving_actions, task.solutions):
            assert CellAction(cell=cell, radius=radius).normalized() == pytest.approx(triple)


def test_a_seeded_sample_is_confirmed_by_the_simulator(tasks):
    rng = np.random.default_rng(0)
    for i in rng.choice(len(tasks), size=min(12, len(tasks)), replace=False):
        simulator = TaskSimulator(tasks[i])
        assert not simulator.evaluate(None).solved, tasks[i].task_id
        assert simulator.evaluate(tuple(tasks[i].solutions[0])).solved, tasks[i].task_id


def test_split_shares(tasks):
    templates = {t.template for t in tasks}
    within, cross = split_ids(tasks, "within-test"), split_ids(tasks, "cross-test")
    train, test = split_ids(tasks, "train"), split_ids(tasks, "test")
    assert {t[:5] for t in cross} <= templates and len({t[:5] for t in cross}) == min(5, len(templates))
    assert set(test) == set(within) | set(cross)
    assert not set(train) & set(test) and set(train) | set(test) == {t.task_id for t in tasks}


def test_default_env_plays_the_packaged_set(tasks):
    env = PhyreEnv(record_keyframes=False)
    task_id = env.task_ids("test")[0]
    env.reset(options={"task_id": task_id})
    cell, radius = env.task.solving_actions[0]
    _, reward, terminated, _, info = env.step(f"Cell: {cell}, Radius: {radius}")
    assert reward == 1.0 and terminated and info["keyframes"] == []


def test_the_index_splits_and_plays_as_the_validated_tasks_do(tasks):
    for fold in (0, 3):
        index, by_id = task_set(fold=fold)
        for split in SPLITS:
            assert index.ids(split) == split_ids(tasks, split, fold), (fold, split)
    codec = PhyreCodec()
    for task in tasks:
        plays = [(codec.format(CellAction(cell=c, radius=r)),) for c, r in task.solving_actions]
        assert index.solutions(task.task_id) == plays and by_id[task.task_id] == task


def test_a_packaged_task_is_validated_when_first_used(monkeypatch):
    packaged_table.cache_clear()
    tasks_module._task_set.cache_clear()
    validated = []
    parse_task = tasks_module.parse_task

    def counted(index, item):
        validated.append(item["task_id"])
        return parse_task(index, item)

    monkeypatch.setattr(tasks_module, "parse_task", counted)
    env = PhyreEnv(record_keyframes=False)
    first = env.task_ids("test")[0]
    assert validated == [] and env.solutions(first) and validated == []  # plays come from the index
    for _ in range(2):
        env.begin(first)
        env.act(env.solutions(first)[0][0])
    assert validated == [first]


def test_a_packaged_task_that_fails_validation_says_so_in_one_line():
    lazy = tasks_module.lazy_tasks({"00000:000": (7, {"task_id": "00000:000"})}, "packaged task set")
    assert "00000:000" in lazy and len(lazy) == 1
    with pytest.raises(TaskFileError, match=r"^packaged task set: task 7 \('00000:000'\): template: Field required"):
        lazy["00000:000"]
