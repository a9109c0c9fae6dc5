"""The benchmark's env contract: the conformance kit, the task sets' splits and solving plays, the errors a user sees,
and the prompt a policy receives for a level."""

import contextlib
import gzip
import hashlib
import json
from pathlib import Path

import pytest

from icprl_core.models import DecisionRequest
from icprl_core.prompting import vla_prompt
from icprl_core.tasks import TaskFileError, UnknownSplit, UnknownTask
from icprl_core.testing import check_env_plugin
from icprl_envs_kinetix.env import KinetixEnv
from icprl_envs_kinetix import tasks as tasks_module
from icprl_envs_kinetix.tasks import OwnLevels

# published figures depend on these orders: the same seeds must give the same records
TEST_ORDER_DIGEST = "576a9c9125d24aa5"
TRAIN_ORDER_DIGEST = "8426310ec773722c"


@pytest.fixture(scope="module")
def env():
    return KinetixEnv(record_keyframes=False)


def test_own_set_conforms():
    report = check_env_plugin("kinetix", tasks=20)
    assert any(check.startswith("solutions [train") for check in report.checks)


def test_official_levels_conform(level_dir):
    check_env_plugin("kinetix", tasks=20, options={"level_dir": str(level_dir)})


def test_own_splits_keep_their_sizes_and_order(env):
    test, train = env.task_ids("test"), env.task_ids("train")
    assert env.tasks.splits == ("test", "train")
    assert (len(test), len(train)) == (77, 94)
    assert test[:4] == ["s/thrust_hop_01", "m/side_thrusters_01", "l/lander_01", "s/one_wheel_01"]
    assert train[:3] == ["s/thrust_hop_train_01", "m/side_thrusters_train_01", "l/lander_train_01"]
    assert hashlib.sha256("\n".join(test).encode()).hexdigest()[:16] == TEST_ORDER_DIGEST
    assert hashlib.sha256("\n".join(train).encode()).hexdigest()[:16] == TRAIN_ORDER_DIGEST


def test_unknown_split_names_the_splits_there_are(env):
    with pytest.raises(UnknownSplit, match="kinetix has no split 'dev'; its splits: test, train"):
        env.task_ids("dev")


def test_the_official_levels_are_one_test_split(level_dir):
    official = KinetixEnv(level_dir=level_dir)
    assert official.tasks.splits == ("test",)
    with pytest.raises(UnknownSplit, match="no split 'train'; its splits: test$"):
        official.task_ids("train")


def test_unknown_task_and_bad_options_fail_clearly(env):
    with pytest.raises(UnknownTask, match="kinetix has no task 's/nope'"):
        env.reset(options={"task_id": "s/nope"})
    with pytest.raises(ValueError, match="task_set must be 'own' or 'official'"):
        KinetixEnv(task_set="mystery")
    with pytest.raises(ValueError, match="task_file"):
        KinetixEnv(task_set="official", task_file="tasks.json")


def test_solutions_are_the_recorded_solutions_as_canonical_texts(env):
    for task in OwnLevels().file.tasks:
        plays = env.solutions(task.task_id)
        assert plays == [tuple(json.dumps(vector) for vector in task.solution)], task.task_id
    assert env.solutions("m/two_link_arm_01")[0][0].startswith("[")


def test_official_levels_have_no_recorded_plays_and_only_their_own_ids(level_dir):
    official = KinetixEnv(level_dir=level_dir)
    assert official.solutions("s/h0_weak_thrust") == []
    with pytest.raises(UnknownTask, match="'s/thrust_hop_01'"):
        official.levels.level("s/thrust_hop_01")


def test_the_policy_is_told_the_levels_own_action_format(env):
    prompts = {}
    for task_id in ("m/side_thrusters_01", "s/one_wheel_01"):
        env.reset(options={"task_id": task_id})
        request = DecisionRequest(env="kinetix", task_id=task_id, protocol=env.protocol, observation=env.observation,
                                  attempt=1, seed=0, codec=env.codec)
        prompts[task_id] = vla_prompt(request).text
    assert "exactly 2 integers, in the order [T1, T2]: each thruster entry is 0 (off) or 1 (on)" in prompts[
        "m/side_thrusters_01"]
    assert "in the order [M1]: each motor entry is 0 (off), 1 (forward) or 2 (reverse)" in prompts["s/one_wheel_01"]
    assert "[T1, T2]" not in prompts["s/one_wheel_01"]


# ---- a user's task file -------------------------------------------------------------------------------------------
def own_file_data(n: int = 3) -> dict:
    data = OwnLevels().file.model_dump(mode="json")
    data["tasks"] = data["tasks"][:n]
    return data


def write(path, data) -> str:
    path.write_text(json.dumps(data))
    return str(path)


def test_a_users_task_file_is_a_task_set(tmp_path):
    data = own_file_data()
    path = tmp_path / "mine.json.gz"
    path.write_bytes(gzip.compress(json.dumps(data).encode()))
    env = KinetixEnv(task_file=path, record_keyframes=False)
    first = data["tasks"][0]
    assert env.task_ids(first["split"]) == [t["task_id"] for t in data["tasks"] if t["split"] == first["split"]]
    env.reset(options={"task_id": first["task_id"]})
    for text in env.solutions(first["task_id"])[0]:
        _, reward, terminated, _, info = env.step(text)
    assert terminated and reward == 1.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["tasks"][0].update(solution=[[7, 7]]), r"tasks\.0: solution decision 1: "),
        (lambda d: d["tasks"][0].update(solution=[]), r"tasks\.0\.solution: List should have at least 1 item"),
        (lambda d: d["tasks"][0].update(task_id="x/odd"), r"tasks\.0\.task_id: String should match pattern"),
        (lambda d: d["tasks"][1].update(task_id=d["tasks"][0]["task_id"]), "task ids given more than once: "),
        (lambda d: d.pop("tasks"), r"tasks: Field required"),
    ],
)
def test_a_bad_task_file_is_one_line_naming_it(tmp_path, change, message):
    data = own_file_data()
    change(data)
    path = write(tmp_path / "bad.json", data)
    with pytest.raises(TaskFileError, match=message) as caught:
        KinetixEnv(task_file=path)
    assert str(caught.value).startswith(f"task file {path}: ") and "\n" not in str(caught.value)


def test_a_task_file_that_is_not_json_or_not_there_is_one_line(tmp_path):
    with pytest.raises(TaskFileError, match="does not exist"):
        KinetixEnv(task_file=tmp_path / "missing.json")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(TaskFileError, match=f"task file {deep}: JSON nested too deeply"):
        KinetixEnv(task_file=deep)


def test_a_bad_level_file_is_one_line_naming_it(tmp_path, blue_drop):
    for size in ("s", "m", "l"):
        (tmp_path / size).mkdir()
    write(tmp_path / "s" / "drop.json", blue_drop.model_dump(mode="json"))
    (tmp_path / "m" / "broken.json").write_text('{"env_state": {"polygon": [{"n_vertices": "many"}]}}')
    env = KinetixEnv(level_dir=tmp_path)
    assert env.task_ids() == ["s/drop", "m/broken"]
    env.reset(options={"task_id": "s/drop"})
    with pytest.raises(TaskFileError, match=f"level file {tmp_path / 'm' / 'broken.json'}: env_state.polygon.0"):
        env.reset(options={"task_id": "m/broken"})


def test_the_packaged_set_is_indexed_up_front_and_each_level_validated_when_first_played(tmp_path, monkeypatch):
    data = own_file_data(4)
    good, bad = data["tasks"][0]["task_id"], data["tasks"][1]["task_id"]
    data["tasks"][1]["level"]["env_state"]["polygon"] = "not a list of shapes"
    path = Path(write(tmp_path / "p.json", data))
    monkeypatch.setattr(tasks_module, "_packaged_path", lambda: contextlib.nullcontext(path))
    index, lazy = tasks_module._packaged.__wrapped__()  # the packaged reader on this file, past its per-process cache
    assert bad in index and len(lazy) == 4
    assert index.solutions(good) == [tuple(map(json.dumps, data["tasks"][0]["solution"]))]
    with pytest.raises(TaskFileError) as raised:
        lazy[bad]
    message = str(raised.value)
    assert message.startswith(f"packaged task file {path}: task {bad}: level.env_state.polygon") and "\n" not in message
    data["tasks"][2]["task_id"] = good
    write(tmp_path / "p.json", data)
    with pytest.raises(TaskFileError, match="task ids given more than once"):
        tasks_module._packaged.__wrapped__()
