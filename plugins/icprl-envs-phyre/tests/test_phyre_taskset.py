"""The packaged task set: schema, ids, splits, and a seeded sample re-simulated (the full check is a benchmark)."""

import numpy as np
import pytest

from icprl_envs_phyre.phyre.codec import CellAction
from icprl_envs_phyre.phyre.env import PhyreEnv
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import packaged_tasks, split_ids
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
