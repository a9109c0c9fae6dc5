"""`icprl curate`: balanced solving/failing examples with keyframes and annotations, resumable; `train-wm` errors."""

import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from icprl_testenv.env import TossCodec
from installed import each_env, installed
from venvs import PluginVenv

import icprl_core
from icprl_core.cli import cli
from icprl_core.curate import failing_actions, replay, simulate_label, solving_actions
from icprl_core.env import start


def test_curate_builds_a_balanced_diverse_dataset_and_resumes(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "data"
    args = ["curate", "--env", "toss", "--split", "all", "--cap", "2", "--out", str(out)]
    result = plugin_venv.icprl(*args, check=True)
    examples = [json.loads(line) for line in (out / "examples.jsonl").read_text().splitlines()]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["format"] == "icprl-wm-v1" and manifest["cap"] == 2
    codec = TossCodec()
    by_task = {}
    for e in examples:
        by_task.setdefault(e["task_id"], []).append(e)
        assert len(e["frames"]) == 5 and all((out / f).exists() for f in e["frames"])
        assert (out / e["initial"]).exists() and (out / e["annotated"]).exists()
        assert e["annotation"].endswith("Label: Success" if e["label"] else "Label: Fail")
    for task, items in by_task.items():
        positives = [e for e in items if e["label"]]
        negatives = [e for e in items if not e["label"]]
        assert 1 <= len(positives) <= 2 and len(negatives) == len(positives)
        for n in negatives:  # every failure keeps distance >= epsilon from every other chosen action
            others = [codec.parse(e["action_text"]) for e in items if e is not n]
            assert all(codec.distance(codec.parse(n["action_text"]), o) >= codec.epsilon for o in others)
    assert result.stdout.startswith("12 tasks: ")  # 12 tasks tried; those with no solving action give no examples
    again = plugin_venv.icprl(*args)
    assert again.returncode != 0 and "--resume" in again.stderr
    whole = {name: (out / name).read_bytes() for name in ("examples.jsonl", "done.jsonl")}
    # a kill after some tasks: drop the last task's done marker and tear the examples file
    done = (out / "done.jsonl").read_text().splitlines()
    (out / "done.jsonl").write_text("\n".join(done[:-1]) + "\n")
    with open(out / "examples.jsonl", "a") as handle:
        handle.write('{"torn": ')
    plugin_venv.icprl(*args, "--resume", check=True)
    resumed = [json.loads(line) for line in (out / "examples.jsonl").read_text().splitlines()]
    assert sorted(e["id"] for e in resumed) == sorted(e["id"] for e in examples)
    assert {name: (out / name).read_bytes() for name in whole} == whole  # the bytes of a dataset curated at once


def test_train_wm_names_the_backends_that_can_train(plugin_venv: PluginVenv, tmp_path):
    result = plugin_venv.icprl("train-wm", "--backend", "oracle", "--data", str(tmp_path), "--out", str(tmp_path / "m"))
    assert result.returncode != 0 and "has no trainer" in result.stderr


def test_curate_on_two_workers_gives_the_same_examples_and_resume_checks_the_configuration(plugin_venv, tmp_path):
    args = ["curate", "--env", "toss", "--split", "all", "--cap", "2"]
    one, two = tmp_path / "one", tmp_path / "two"
    plugin_venv.icprl(*args, "--out", str(one), check=True)
    plugin_venv.icprl(*args, "--workers", "2", "--out", str(two), check=True)

    def examples(out):
        return sorted((e["id"], e["action_text"], e["label"]) for e in map(json.loads, (out / "examples.jsonl").open()))

    assert examples(one) == examples(two) and any(label for _, _, label in examples(one))
    changed = plugin_venv.icprl(*args, "--cap", "3", "--out", str(one), "--resume")
    assert changed.returncode != 0
    assert changed.stderr.strip().splitlines() == [f"Error: --resume with a different configuration (cap changed) than {one}"]
    nope = plugin_venv.icprl("curate", "--env", "toss", "--split", "nope", "--out", str(tmp_path / "x"))
    assert nope.stderr.strip().splitlines() == ["Error: toss has no split 'nope'; its splits: test, train, all"]
    assert not (tmp_path / "x").exists()  # nothing written for a run that cannot start


def test_resume_refuses_a_dataset_whose_env_changed_under_the_same_name(fresh_venv, tmp_path):
    plugin = fresh_venv.install_copy("icprl-testenv", tmp_path / "icprl-testenv")
    out = tmp_path / "data"
    args = ["curate", "--env", "toss", "--split", "all", "--cap", "1", "--out", str(out)]
    fresh_venv.icprl(*args, check=True)
    components = json.loads((out / "provenance.json").read_text())
    assert sorted(components) == ["annotators:template", "environments:toss"]
    fresh_venv.icprl(*args, "--resume", check=True)
    fresh_venv.upgrade_testenv(plugin)
    changed = fresh_venv.icprl(*args, "--resume")
    assert changed.returncode != 0 and changed.stderr.strip().splitlines() == [
        f"Error: --resume: {out} began with other components (environment toss: icprl-testenv 0.3.0 -> icprl-testenv "
        "0.4.0; environment toss: tasks 12 -> 14); its examples would come from two setups: curate it again into "
        "another --out"]


@pytest.mark.parametrize("env", each_env())
def test_curate_runs_on_every_env_train_split(env, tmp_path):
    out = tmp_path / "data"
    done = subprocess.run([sys.executable, "-m", "icprl_core", "curate", "--env", env, "--split", "train", "--tasks", "2",
                           "--cap", "2", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("2 tasks: ")
    assert len((out / "done.jsonl").read_text().splitlines()) == 2


def test_no_frames_keeps_no_keyframes(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "data"
    plugin_venv.icprl("curate", "--env", "toss", "--split", "all", "--cap", "1", "--no-frames", "--out", str(out),
                      check=True)
    examples = [json.loads(line) for line in (out / "examples.jsonl").read_text().splitlines()]
    assert examples and all(e["frames"] == [] for e in examples)
    assert not list(out.glob("images/*/*/*_k*.png")) and json.loads((out / "manifest.json").read_text())["frames"] is False


@installed("cutrope")
def test_failing_actions_are_drawn_and_parsed_in_the_tasks_initial_state():
    """Cut the Rope's codec reads the live ropes: the solving cut, parsed after a simulation had made it, was refused
    ("Pin 1 was already cut") and stopped `icprl curate` on the test split."""
    env, task = icprl_core.make("cutrope"), "box3-02"
    rng = np.random.default_rng(0)
    start(env, task)
    chosen = solving_actions(env, task, 4, rng)
    failures = failing_actions(env, task, chosen, rng)
    assert chosen == ["[cut_pin(id=1)]"] and len(failures) == 1
    start(env, task)
    assert [env.codec.format(env.codec.parse(text)) for text in failures] == failures


@installed("iphyre")
def test_sampled_solving_actions_skip_the_recorded_plays_and_reach_the_manifest(tmp_path):
    env = icprl_core.make("iphyre")
    task = env.task_ids("train")[0]
    start(env, task)
    recorded = {play[0] for play in env.solutions(task)}
    found = solving_actions(env, task, 8, np.random.default_rng(0), solving="sampled", tries=200)
    assert found and not recorded & set(found)
    assert all(simulate_label(env, task, text)["solved"] for text in found)
    out = tmp_path / "data"
    args = ["curate", "--env", "iphyre", "--tasks", "1", "--cap", "2", "--samples", "100", "--no-frames", "--out", str(out)]
    assert CliRunner().invoke(cli, [*args, "--solving", "sampled"]).exit_code == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["solving"] == "sampled" and manifest["samples"] == 100
    examples = [json.loads(line) for line in (out / "examples.jsonl").read_text().splitlines()]
    assert {e["action_text"] for e in examples if e["label"]}.isdisjoint(recorded)
    refused = CliRunner().invoke(cli, [*args, "--solving", "recorded", "--resume"])
    assert refused.exit_code != 0 and "solving changed" in refused.output


@installed("iphyre")
def test_both_keeps_the_recorded_solving_actions_and_fills_the_cap_with_sampled_ones(tmp_path):
    env = icprl_core.make("iphyre")
    task = env.task_ids("train")[0]
    start(env, task)
    recorded = solving_actions(env, task, 64, np.random.default_rng(0))
    both = solving_actions(env, task, len(recorded) + 3, np.random.default_rng(0), solving="both", tries=200)
    assert both[:len(recorded)] == recorded and len(both) == len(recorded) + 3
    assert not set(both[len(recorded):]) & set(recorded)
    assert all(simulate_label(env, task, text)["solved"] for text in both)
    assert solving_actions(env, task, 1, np.random.default_rng(0), solving="both") == solving_actions(
        env, task, 1, np.random.default_rng(0))  # more recorded ones (5) than the cap: spread as `recorded` does
    out = tmp_path / "data"
    result = CliRunner().invoke(cli, ["curate", "--env", "iphyre", "--tasks", "1", "--cap", "8", "--samples", "100",
                                      "--no-frames", "--solving", "both", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "manifest.json").read_text())["solving"] == "both"
    examples = [json.loads(line) for line in (out / "examples.jsonl").read_text().splitlines()]
    solving = [e["action_text"] for e in examples if e["label"]]
    assert set(recorded) <= set(solving) and len(solving) > len(recorded)


@installed("kinetix")
def test_states_along_the_recorded_solutions_give_examples_labelled_from_there(tmp_path):
    env = icprl_core.make("kinetix")
    task = env.task_ids("train")[3]
    start(env, task)
    prefixes = {tuple(play[:k]) for play in env.solutions(task) for k in range(1, len(play))}
    out = tmp_path / "data"
    args = ["curate", "--env", "kinetix", "--split", "train", "--tasks", "4", "--no-frames", "--out", str(out)]
    assert CliRunner().invoke(cli, [*args, "--states", "solutions"]).exit_code == 0
    assert json.loads((out / "manifest.json").read_text())["states"] == "solutions"
    examples = [json.loads(line) for line in (out / "examples.jsonl").read_text().splitlines()]
    later = [e for e in examples if e["task_id"] == task and e["prefix"]]
    assert later and {tuple(e["prefix"]) for e in later} <= prefixes
    first = [e for e in examples if e["task_id"] == task and not e["prefix"]]
    assert first and len({e["annotated"] for e in first}) == 1
    initial = (out / first[0]["annotated"]).read_bytes()
    for e in later:  # the label is the action's, kept, from the state the prefix leads to; so are the images
        assert simulate_label(env, task, e["action_text"], e["prefix"])["solved"] == bool(e["label"])
        replay(env, task, e["prefix"])
        assert e["observation_text"] == env.observation.text
        assert (out / e["annotated"]).read_bytes() != initial
    refused = CliRunner().invoke(cli, [*args, "--resume"])
    assert refused.exit_code != 0 and "states changed" in refused.output


@installed("cutrope")
def test_lookahead_labels_a_first_cut_by_the_best_next_action_and_reaches_the_manifest(tmp_path):
    """Kept, the first cut of a level that needs two fails whichever cut it is; with one more decision taken well the
    recorded play's first cut solves, and the dataset says which continuation labelled it."""
    env = icprl_core.make("cutrope")
    task, first = next((t, play[0]) for t in env.task_ids("test") for play in env.solutions(t)
                       if len(play) == 2 and not simulate_label(env, t, play[0])["solved"])
    assert simulate_label(env, task, first, continuation="lookahead")["solved"]
    out = tmp_path / "data"
    args = ["curate", "--env", "cutrope", "--split", "test", "--tasks", "4", "--no-frames", "--out", str(out)]
    assert CliRunner().invoke(cli, [*args, "--continuation", "lookahead"]).exit_code == 0
    assert json.loads((out / "manifest.json").read_text())["continuation"] == "lookahead"
    examples = [json.loads(line) for line in (out / "examples.jsonl").read_text().splitlines()]
    assert examples and all(e["frames"] == [] for e in examples)
    for e in examples:
        assert simulate_label(env, e["task_id"], e["action_text"], continuation="lookahead")["solved"] == e["label"]
    assert any(not simulate_label(env, e["task_id"], e["action_text"])["solved"] for e in examples if e["label"])
    refused = CliRunner().invoke(cli, [*args, "--resume"])
    assert refused.exit_code != 0 and "continuation changed" in refused.output


@installed("angrybirds")
def test_lookahead_over_a_space_too_large_to_enumerate_is_one_line(tmp_path):
    args = ["curate", "--env", "angrybirds", "--split", "test", "--tasks", "1", "--no-frames", "--out", str(tmp_path)]
    refused = CliRunner().invoke(cli, [*args, "--continuation", "lookahead"])
    assert refused.exit_code != 0
    assert "Error: --continuation lookahead needs at most 4096 enumerated actions per state" in refused.output
    assert len(refused.output.strip().splitlines()) == 1


@installed("cutrope")
def test_a_prefix_that_ends_the_attempt_leaves_no_decision_state():
    env = icprl_core.make("cutrope")
    task = "box3-02"
    solving = solving_actions(env, task, 1, np.random.default_rng(0))
    assert replay(env, task, []) and replay(env, task, solving)
    assert not replay(env, task, solving * 3)  # solved at the second step: the third is never taken, nor refused


@installed("cutrope")
def test_the_dataset_keeps_the_split_s_order_whatever_order_the_workers_finish_in(tmp_path, monkeypatch):
    from icprl_core.builtins.local_executor import LocalExecutor

    args = ["curate", "--env", "cutrope", "--split", "train", "--tasks", "4", "--cap", "1", "--no-frames"]
    assert CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "in-order")]).exit_code == 0

    def backwards(self, work, batches):  # the last task finishes first, as a slow first task on two workers does
        yield from reversed([work(batch) for batch in batches])

    monkeypatch.setattr(LocalExecutor, "run", backwards)
    assert CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "backwards")]).exit_code == 0
    first, second = ((tmp_path / name / "examples.jsonl").read_text() for name in ("in-order", "backwards"))
    assert first == second and len({json.loads(line)["task_id"] for line in first.splitlines()}) >= 2
