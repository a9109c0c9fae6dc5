"""The solver and the generator's filter: found solutions replay to success; trivial levels are refused."""

import json
import math

import numpy as np
import pytest

from icprl_core.tasks import read_json_file
from icprl_envs_kinetix import tasks
from icprl_envs_kinetix.build_tasks import BLUE, FIXED, GREEN, MAX_RANDOM_RATE, LevelBuilder, try_candidate
from icprl_envs_kinetix.codec import codec_for_level
from icprl_envs_kinetix.physics import EVENT_GOAL
from icprl_envs_kinetix.solver import beam_search, random_rollouts, replay


def rocket_level():
    """A green box on the floor with an upward thruster, a blue bar above it: solved only by firing."""
    b = LevelBuilder()
    box = b.box(2.5, 0.6, 0.4, 0.4, role=GREEN)
    b.thruster(box, math.pi / 2, 2.0 * 0.16 * 9.81 / 10.0)  # twice gravity
    b.box(2.5, 2.0, 1.0, 0.1, role=BLUE, fixed=FIXED)
    return b.level()


def test_beam_search_finds_a_solution_that_replays():
    level = rocket_level()
    codec = codec_for_level(level)
    assert replay(level, []).event != EVENT_GOAL
    solution = beam_search(level, codec, width=2)
    assert solution is not None
    assert replay(level, solution).event == EVENT_GOAL


def test_generator_refuses_a_level_that_doing_nothing_solves(blue_drop):
    # blue_drop has no controls: the green ball falls onto blue by itself
    assert replay(blue_drop, []).event == EVENT_GOAL
    assert try_candidate(blue_drop, seed=0) is None


def test_generator_refuses_a_level_that_random_play_wins_too_often():
    level = rocket_level()
    rollouts = random_rollouts(level, codec_for_level(level), np.random.default_rng(0), 12)
    assert sum(r.event == EVENT_GOAL for _, r in rollouts) > MAX_RANDOM_RATE * 12
    assert try_candidate(level, seed=0) is None


def _shipped():
    with tasks._packaged_path() as path:  # the raw file: --train-only reads and writes it as it is
        return read_json_file(path)


def test_a_train_task_is_remade_from_its_seed_as_shipped(monkeypatch):
    from icprl_envs_kinetix import build_tasks

    monkeypatch.setitem(build_tasks.PER_TEMPLATE, "train", 1)
    made = build_tasks.template_tasks("two_link_arm", "train", {}, None, log=lambda line: None)
    shipped = {task["task_id"]: task for task in _shipped()["tasks"]}
    assert [task["task_id"] for task in made] == ["m/two_link_arm_train_01"]
    assert made[0] == shipped["m/two_link_arm_train_01"]


def test_train_only_keeps_the_test_tasks_and_only_adds_train_ones(tmp_path):
    """`--train-only` with fewer train tasks per template: the test tasks as they are, the train ones a prefix of the
    shipped ones, in a whole build's order (a cache of the shipped records stands in for the solver)."""
    from icprl_envs_kinetix import build_tasks

    data = _shipped()
    cache = tmp_path / "cache.jsonl"
    firsts = {}
    for task in data["tasks"]:
        if task["split"] == "train":
            firsts.setdefault(task["template"], task)
    with cache.open("w") as handle:
        for name, task in firsts.items():
            base = (list(build_tasks.TEMPLATES).index(name) * 10 + 1) * 1000
            for seed in range(base, task["seed"] + 1):
                record = {k: task[k] for k in ("solution", "solution_steps", "random_success_rate")}
                handle.write(json.dumps({"key": f"{name}:{seed}", "record": record if seed == task["seed"] else None})
                             + "\n")
    made = build_tasks.with_train(data, cache, log=lambda line: None, per_template=1)
    test = [t for t in data["tasks"] if t["split"] == "test"]
    assert made["tasks"] == [t for name in build_tasks.TEMPLATES  # in a whole build's order: per template, test first
                             for t in (*[t for t in test if t["template"] == name], firsts[name])]
    assert made["generator"]["per_template"] == {"test": 12, "train": 1}


def test_train_only_refuses_more_tries_than_a_split_has_seeds():
    """A template's train seeds are a block of SEEDS_PER_SPLIT: more tries would draw the next split's."""
    from icprl_envs_kinetix import build_tasks

    with pytest.raises(ValueError, match="at most 1000"):
        build_tasks.with_train(_shipped(), max_tries=1001, log=lambda line: None)


def test_a_validation_set_keeps_the_test_tasks_and_the_last_train_tasks_of_each_template():
    from icprl_envs_kinetix import build_tasks

    data = _shipped()
    held = build_tasks.validation_set(data, 2, {"thrust_hop": 1})
    test = [t for t in data["tasks"] if t["split"] == "test"]
    assert [t for t in held["tasks"] if t["split"] == "test"] == test
    train = [t["task_id"] for t in held["tasks"] if t["split"] == "train"]
    assert train == [t["task_id"] for name in build_tasks.TEMPLATES
                     for t in [t for t in data["tasks"] if t["split"] == "train" and t["template"] == name]
                     [-(1 if name == "thrust_hop" else 2):]]
    with pytest.raises(ValueError, match="unknown template nosuch"):
        build_tasks.validation_set(data, 2, {"nosuch": 1})
