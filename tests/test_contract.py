"""The env contract (`icprl_core.tasks`, `protocols.Environment`) and its conformance kit, on the test env and on
deliberately broken ones; the one-line errors a user sees for splits, tasks, task files and results files."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from icprl_testenv.env import PROMPTS, TossCodec, TossEnv
from installed import ENVS, each_env, installed
from venvs import PluginVenv

from icprl_core.models import DecisionRequest
from icprl_core.prompting import PromptError, vla_prompt
from icprl_core.tasks import Lazily, TaskFileError, TaskIndex, UnknownSplit, UnknownTask, read_json_file
from icprl_core.testing import ConformanceError, check_env_plugin

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("mode", ["single", "steps", "carry"])
def test_the_test_env_passes_the_kit(mode):
    report = check_env_plugin(TossEnv(mode=mode), tasks=20)
    assert not report.failures and len(report.checks) > 20


class UnfilledPrompt(TossEnv):
    def _load(self, task_id):
        super()._load(task_id)
        self.protocol = self.protocol.model_copy(
            update={"prompts": PROMPTS.model_copy(update={"action_format": "Index 0 to $max_index."})})


class SplitAsValueError(TossEnv):
    def task_ids(self, split="test"):
        if split not in self.tasks.splits:
            raise ValueError(f"no split {split}")
        return super().task_ids(split)


class LooseFormat(TossCodec):
    def format(self, action):  # not canonical: its own parse cannot read it back
        return f"Power: {action.power}, Angle: {action.angle}"


class NonCanonical(TossEnv):
    codec = LooseFormat()


class ListsTwice(TossCodec):
    def actions(self):
        return super().actions() + super().actions()[:1]


class ListsTooFew(TossCodec):
    def actions(self):  # sample draws powers 1-5
        return [a for a in super().actions() if a.power < 5]


class RepeatedList(TossEnv):
    codec = ListsTwice()


class ShortList(TossEnv):
    codec = ListsTooFew()


@pytest.mark.parametrize("broken, expected", [
    (UnfilledPrompt, "prompts [test toss-01]: ConformanceError: unfilled placeholders after reset: "
                     "{'action_format': ['max_index']}"),
    (SplitAsValueError, "unknown split: ConformanceError: an unknown split raised ValueError"),
    (NonCanonical, "codec [test toss-01]: InvalidAction: expected 'Angle: A, Power: P', got 'Power: "),
    (RepeatedList, "actions [test toss-01]: ConformanceError: actions() lists 26 actions, 1 of them twice "
                   "(first: 'Angle: 15, Power: 1')"),
    (ShortList, "actions [test toss-01]: ConformanceError: sample drew 'Angle: "),
])
def test_the_kit_catches_a_broken_env(broken, expected):
    with pytest.raises(ConformanceError) as caught:
        check_env_plugin(broken(), tasks=2)
    assert any(line.startswith(expected) for line in str(caught.value).splitlines()), str(caught.value)


def test_a_prompt_with_an_unfilled_placeholder_is_refused_naming_env_task_and_placeholder():
    env = UnfilledPrompt()
    env.reset(options={"task_id": "toss-01"})
    request = DecisionRequest(env="toss", task_id="toss-01", protocol=env.protocol, observation=env.observation,
                              attempt=1, seed=0, codec=env.codec)
    with pytest.raises(PromptError, match=r"^toss task 'toss-01': its prompt still holds \$max_index \(in action_format\)"):
        vla_prompt(request)


def test_lazily_makes_each_value_once_and_only_for_its_keys():
    made = []
    plays = Lazily(["a", "b"], lambda key: made.append(key) or [(key * 2,)])
    assert list(plays) == ["a", "b"] and len(plays) == 2 and made == []
    index = TaskIndex("toy", {"test": ["a", "b"]}, plays)
    assert index.solutions("a") == [("aa",)] == index.solutions("a") and made == ["a"]
    assert "c" not in plays and plays.get("c") is None and made == ["a"]
    with pytest.raises(KeyError):
        plays["c"]


def test_task_index_errors_are_one_line_naming_what_exists():
    tasks = TaskIndex("demo", {"test": ["a", "b"], "train": ["c"]}, {"a": [["x"]]})
    with pytest.raises(UnknownSplit) as split:
        tasks.ids("nope")
    assert str(split.value) == "demo has no split 'nope'; its splits: test, train"
    with pytest.raises(UnknownTask) as task:
        tasks.solutions("zz")
    assert str(task.value) == "demo has no task 'zz' (its ids look like 'a')"
    assert tasks.solutions("a") == [("x",)] and tasks.solutions("c") == []
    with pytest.raises(ValueError, match="names a task twice"):
        TaskIndex("demo", {"test": ["a", "a"]})


def test_a_task_file_nested_200000_deep_is_one_line(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(TaskFileError) as caught:
        read_json_file(path)
    assert str(caught.value) == f"task file {path}: JSON nested too deeply to be a task file"
    (tmp_path / "nan.json").write_text('{"x": NaN}')
    with pytest.raises(TaskFileError, match="NaN is not a number JSON allows"):
        read_json_file(tmp_path / "nan.json")
    with pytest.raises(TaskFileError, match="does not exist"):
        read_json_file(tmp_path / "missing.json")


def test_resume_on_a_corrupt_line_names_it_and_changes_nothing(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "run"
    args = ["bench", "--env", "toss", "--out", str(out)]
    plugin_venv.icprl(*args, check=True)
    path = out / "episodes.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    lines[2] = '{"env": "toss", "not": "a record"}\n'
    path.write_text("".join(lines))
    before = path.read_bytes()
    result = plugin_venv.icprl(*args, "--resume")
    assert result.returncode != 0
    assert result.stderr.strip().splitlines() == [
        f"Error: {path}, line 3: not an episode record (task_id: Field required (and 9 more)); nothing was "
        "changed: repair or remove that line, or start another --out"]
    assert path.read_bytes() == before


def icprl(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "icprl_core", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


@pytest.mark.parametrize("env", each_env())
def test_an_unknown_split_is_one_line_naming_the_splits(env, tmp_path):
    result = icprl("bench", "--env", env, "--split", "nope", "--out", str(tmp_path / "run"))
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {env} has no split 'nope'; its splits: "), lines
    assert "test" in lines[0]


@installed("phyre")
def test_show_of_an_unknown_task_is_one_line(tmp_path):
    result = icprl("show", "--env", "phyre", "--task", "99999:999", "--out", str(tmp_path / "x.png"))
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: phyre has no task '99999:999' (its ids look like '0"), lines


@installed(*ENVS)
def test_every_env_is_made_from_the_repository_root():
    code = f"import icprl_core; print(sorted(type(icprl_core.make(n)).__name__ for n in {ENVS!r}))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(json.loads(done.stdout.replace("'", '"'))) == 6


@installed(*ENVS)
def test_a_text_only_run_of_every_env_loads_no_drawing_library():
    """MOCK reads no image: a worker playing it (plugins found, envs built, episodes played) never imports PIL."""
    code = (
        "import sys; from icprl_core.models import AgentConfig, EpisodeJob; from icprl_core.plugins import registry; "
        "from icprl_core.runner import run_batch\n"
        f"for env in {ENVS!r}:\n"
        "    task = registry().make_environment(env).task_ids()[0]\n"
        "    [record] = run_batch(AgentConfig(policy='mock'), [EpisodeJob(env=env, task_id=task, run=0, seed=1)])\n"
        "    assert record.error is None and record.attempts, (env, record.error)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('PIL', 'matplotlib')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_no_absolute_machine_path_in_the_tree():
    """Data is found relative to the repository (`icprl_core.testing.reference_path`), never at one machine's path."""
    machine_paths = ["/".join(["", "work", "shared"]), "/".join(["", "work", "main"])]
    if len(REPO.parent.parts) > 2:  # the folder the checkout sits in, unless it is a common one like /tmp
        machine_paths.append(str(REPO.parent) + "/")
    files = subprocess.run(["git", "ls-files", "-z"], capture_output=True, text=True, cwd=REPO).stdout.split("\0")
    hits = []
    for name in filter(None, files):
        path = REPO / name
        if path.suffix in {".gz", ".png", ".safetensors", ".json"} or not path.is_file():
            continue
        text = path.read_text(errors="ignore")
        hits += [f"{name}: {p}" for p in machine_paths if p in text]
    assert not hits, hits
