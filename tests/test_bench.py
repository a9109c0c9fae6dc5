"""`icprl bench` as a user runs it: outputs, resume after SIGKILL, workers, config errors, report and show."""

import json
import re
import os
import pathlib
import signal
import subprocess
import time

import pytest
from venvs import PluginVenv


def episodes(out):
    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]


def key(e):
    return e["env"], e["task_id"], e["run"]


def wait_until(condition, timeout):
    """Poll `condition` until it holds or `timeout` seconds pass."""
    deadline = time.time() + timeout
    while time.time() < deadline and not condition():
        time.sleep(0.05)


def start_bench(venv, args, **popen):
    return subprocess.Popen([venv.python, "-m", "icprl_core", *args], stdout=subprocess.DEVNULL,
                            stderr=popen.pop("stderr", subprocess.DEVNULL), **popen)


def test_outputs_follow_the_schema(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "run"
    done = plugin_venv.icprl("bench", "--env", "toss", "--runs", "2", "--out", str(out), check=True)
    lines = episodes(out)
    assert len(lines) == 12
    required = {"env", "task_id", "run", "seed", "policy", "world_model", "strategy", "solved", "attempts_used", "attempts"}
    assert all(required <= set(e) for e in lines)
    assert {"action_text", "valid", "error", "solved"} <= set(lines[0]["attempts"][0])
    s = json.loads((out / "summary.json").read_text())["toss"]
    assert s["episodes"] == 12 and s["runs"] == 2 and s["policy"] == "mock" and s["world_model"] is None
    assert set(s["success_rate_at"]) == {"1", "2", "3", "4", "5"}
    assert all(0.0 <= v <= 1.0 for v in s["success_rate_at"].values())
    assert "toss Att. 5" in (out / "summary.md").read_text()
    timing = s["timing"]  # where the time went, summed over the episodes' records
    assert set(timing) == {"wall_s", "worker_s", "simulate_s", "render_s", "model_s", "setup_s"}
    assert timing["worker_s"] >= timing["simulate_s"] + timing["model_s"] + timing["render_s"] + timing["setup_s"] > 0
    assert abs(timing["simulate_s"] - sum(e["timing"]["simulate_s"] for e in lines)) < 1e-6
    assert re.search(r"^time: [\d.]+ s wall, [\d.]+ s in workers: simulate \d+%, render \d+%, model calls \d+%, setup \d+%, other",
                     done.stdout, re.M)
    assert (out / "success_vs_attempts.png").read_bytes()[:4] == b"\x89PNG"


def test_sigkill_halfway_then_resume_records_every_episode_exactly_once(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "run"
    args = ["bench", "--env", "toss", "--env-option", "tasks=40", "--env-option", "delay=0.02", "--runs", "2",
            "--batch-size", "1", "--out", str(out)]
    proc = start_bench(plugin_venv, args)
    path = out / "episodes.jsonl"
    wait_until(lambda: path.exists() and len(path.read_text().splitlines()) >= 10, 60)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = len((out / "episodes.jsonl").read_text().splitlines())
    assert 10 <= partial < 40
    plugin_venv.icprl(*args, "--resume", check=True)
    lines = episodes(out)
    assert len(lines) == 40 and len({key(e) for e in lines}) == 40


def proc_stat(path):
    """The fields of a /proc/PID/stat after the command name (state, parent, ...), or None once the process is gone."""
    try:
        return path.read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def children(pid):
    """The processes whose parent is `pid`."""
    return [int(path.parent.name) for path in pathlib.Path("/proc").glob("[0-9]*/stat")
            if (fields := proc_stat(path)) and int(fields[1]) == pid]


def alive(pid):
    fields = proc_stat(pathlib.Path(f"/proc/{pid}/stat"))
    return fields is not None and fields[0] != "Z"


@pytest.mark.skipif(not pathlib.Path("/proc/self/stat").exists(), reason="reads /proc")
def test_workers_exit_when_the_bench_is_killed(plugin_venv: PluginVenv, tmp_path):
    args = ["bench", "--env", "toss", "--env-option", "tasks=40", "--env-option", "delay=0.2", "--workers", "2",
            "--batch-size", "1", "--out", str(tmp_path / "run")]
    proc = start_bench(plugin_venv, args)
    wait_until((tmp_path / "run" / "episodes.jsonl").exists, 60)
    workers = children(proc.pid)
    assert len(workers) >= 2  # two workers (and the resource tracker)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    wait_until(lambda: not any(map(alive, workers)), 20)
    assert not any(map(alive, workers))


def test_ctrl_c_with_workers_stops_at_once_and_resume_finishes(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "run"
    args = ["bench", "--env", "toss", "--env-option", "tasks=40", "--env-option", "delay=0.3", "--runs", "2",
            "--workers", "2", "--batch-size", "8", "--out", str(out)]
    proc = start_bench(plugin_venv, args, stderr=subprocess.PIPE, start_new_session=True)
    wait_until(lambda: (out / "episodes.jsonl").exists() and b"\n" in (out / "episodes.jsonl").read_bytes(), 60)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole process group
    started = time.time()
    _, err = proc.communicate(timeout=30)
    assert time.time() - started < 4  # not after the batches queued to the workers (each takes seconds here)
    assert proc.returncode != 0 and b"Traceback" not in err
    partial = episodes(out)
    assert 1 <= len(partial) < 40
    plugin_venv.icprl(*args, "--resume", check=True)
    assert len({key(e) for e in episodes(out)}) == 40


def test_torn_last_line_is_dropped_on_resume(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "run"
    args = ["bench", "--env", "toss", "--out", str(out)]
    plugin_venv.icprl(*args, check=True)
    text = (out / "episodes.jsonl").read_text().splitlines(keepends=True)
    (out / "episodes.jsonl").write_text("".join(text[:3]) + text[3][:25])
    plugin_venv.icprl(*args, "--resume", check=True)
    assert len({key(e) for e in episodes(out)}) == len(episodes(out)) == 6


def test_same_seed_same_records_whatever_the_workers(plugin_venv: PluginVenv, tmp_path):
    runs = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        plugin_venv.icprl("bench", "--env", "toss", "--env-option", "mode=steps", "--runs", "2", "--seed", "7",
                          "--batch-size", "2", "--workers", str(workers), "--out", str(out), check=True)
        runs[workers] = sorted((json.dumps({k: v for k, v in e.items() if k != "timing"}, sort_keys=True)
                                for e in episodes(out)))
    assert runs[1] == runs[2] and len(runs[1]) == 12


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--env", "nope"], "unknown environment 'nope'; choose from:"),
        (["--env", "toss", "--policy", "psychic"], "unknown policy 'psychic'; choose from: "),
        (["--env", "toss", "--world-model", "crystal"], "unknown world model 'crystal'; choose from:"),
        (["--env", "toss", "--world-model", "oracle", "--strategy", "dice"], "choose from: lcb, optimist, perturbation"),
        (["--env", "toss", "--runs", "0"], "Invalid value for '--runs'"),
        (["--env", "toss", "--split", "dev"], "toss has no split 'dev'; its splits: test, train, all"),
        (["--env", "toss", "--env-option", "colour=red"], "bad options"),
        (["--env", "toss", "--env-option", "mode=sideways"], "environment 'toss': ValueError: mode must be"),
        (["--env", "toss", "--env-option", "tasks=0"], "has no tasks"),
        (["--env", "toss", "--executor", "cloud"], "unknown executor 'cloud'; choose from: local"),
    ],
)
def test_config_errors_exit_non_zero_with_one_line(plugin_venv: PluginVenv, tmp_path, args, expected):
    result = plugin_venv.icprl("bench", *args, "--out", str(tmp_path / "run"))
    assert result.returncode != 0
    assert expected in result.stderr
    assert "Traceback" not in result.stderr


def test_existing_folder_needs_resume_and_resume_needs_the_same_config(plugin_venv: PluginVenv, tmp_path):
    out = str(tmp_path / "run")
    plugin_venv.icprl("bench", "--env", "toss", "--tasks", "2", "--out", out, check=True)
    again = plugin_venv.icprl("bench", "--env", "toss", "--tasks", "2", "--out", out)
    assert again.returncode != 0 and "--resume" in again.stderr
    other = plugin_venv.icprl("bench", "--env", "toss", "--tasks", "2", "--seed", "3", "--out", out, "--resume")
    assert other.returncode != 0 and "seed" in other.stderr


def test_resume_refuses_a_run_whose_plugin_changed_under_the_same_names(fresh_venv: PluginVenv, tmp_path):
    """The same command after an upgrade that changed a default: the run's records would mix two envs."""
    plugin = fresh_venv.install_copy("icprl-testenv", tmp_path / "icprl-testenv")
    out = tmp_path / "run"
    args = ["bench", "--env", "toss", "--tasks", "2", "--out", str(out)]
    fresh_venv.icprl(*args, check=True)
    components = json.loads((out / "provenance.json").read_text())
    assert components["environments:toss"]["options"]["tasks"] == 12
    assert components["policies:mock"]["distribution"] == "icprl"
    fresh_venv.icprl(*args, "--resume", check=True)  # nothing changed: it continues
    recorded = (out / "provenance.json").read_text()
    (out / "provenance.json").write_text("[[[")
    torn = fresh_venv.icprl(*args, "--resume")
    assert torn.returncode != 0 and torn.stderr.strip().startswith(f"Error: {out / 'provenance.json'}: unreadable (")
    assert len(torn.stderr.strip().splitlines()) == 1
    (out / "provenance.json").write_text(recorded)
    fresh_venv.upgrade_testenv(plugin)
    changed = fresh_venv.icprl(*args, "--resume")
    assert changed.returncode != 0 and "Traceback" not in changed.stderr
    assert changed.stderr.strip().splitlines() == [
        f"Error: --resume: {out} began with other components (environment toss: icprl-testenv 0.3.0 -> icprl-testenv "
        "0.4.0; environment toss: tasks 12 -> 14); its records would come from two setups: run it again in another "
        "--out"]
    (out / "provenance.json").unlink()  # a run begun before components were recorded: nothing to compare
    fresh_venv.icprl(*args, "--resume", check=True)


def test_report_merges_runs_and_show_renders(plugin_venv: PluginVenv, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    plugin_venv.icprl("bench", "--env", "toss", "--out", str(a), check=True)
    plugin_venv.icprl("bench", "--env", "toss", "--world-model", "oracle", "--samples", "8", "--out", str(b), check=True)
    c = tmp_path / "c"  # MOCK again with an option of its own: its rows say so, not a second "mock"
    plugin_venv.icprl("bench", "--env", "toss", "--policy-option", "invalid_share=0.5", "--out", str(c), check=True)
    result = plugin_venv.icprl("report", str(a), str(b), str(c), "--out", str(tmp_path / "rep"), check=True)
    table = (tmp_path / "rep" / "report.md").read_text()
    assert "| mock | – |" in table and "| mock | oracle (perturbation) |" in table
    assert "| mock[invalid_share=0.5] | – |" in table and "| mock[invalid_share=0.5] | toss |" in table
    assert (tmp_path / "rep" / "report.png").read_bytes()[:4] == b"\x89PNG"
    assert "Att. 5" in result.stdout
    png = tmp_path / "scene.png"
    plugin_venv.icprl("show", "--env", "toss", "--task", "toss-03", "--annotated", "--out", str(png), check=True)
    assert png.read_bytes()[:4] == b"\x89PNG"
    gif = tmp_path / "attempt.gif"
    plugin_venv.icprl("show", "--env", "toss", "--run", str(a), "--task", "toss-01", "--out", str(gif), check=True)
    assert gif.read_bytes()[:3] == b"GIF"
    bad = plugin_venv.icprl("report", str(tmp_path))
    assert bad.returncode != 0 and "no summary.json" in bad.stderr
    # per group of tasks, from the episodes: here the test split's ids toss-01, 03, 05 | 07, 09, 11
    plugin_venv.icprl("report", str(a), "--out", str(tmp_path / "g"), "--group-by", r"toss-(0[135]|0[79]|11)",
                      check=True)
    grouped = (tmp_path / "g" / "report.md").read_text().split("| Agent | Env | Group |")[1].splitlines()[2:]
    solved = {e["task_id"]: e for e in episodes(a)}
    assert [row.split(" | ")[2] for row in grouped] == ["01", "03", "05", "07", "09", "11"]
    for row in grouped:
        task = "toss-" + row.split(" | ")[2]
        assert row.split(" | ")[3] == "1" and row.split(" | ")[4] == ("100.00%" if solved[task]["solved"] and
                                                                         solved[task]["attempts_used"] == 1 else "0.00%")
    unmatched = plugin_venv.icprl("report", str(a), "--out", str(tmp_path / "g"), "--group-by", "^box")
    assert unmatched.stderr.strip().splitlines() == [f"Error: {a}: no task id matches --group-by '^box'"]


def test_an_episode_that_failed_with_an_error_is_played_again_on_resume(plugin_venv: PluginVenv, tmp_path):
    out = tmp_path / "run"
    args = ["bench", "--env", "toss", "--out", str(out)]
    first = plugin_venv.icprl(*args, env={"TOSS_EXPLODE": "toss-03"}, check=True)
    assert "1 episodes failed with errors" in first.stdout
    jammed = [e for e in episodes(out) if e["error"]]
    assert [e["task_id"] for e in jammed] == ["toss-03"] and "jammed" in jammed[0]["error"]
    plugin_venv.icprl(*args, "--resume", check=True)
    lines = episodes(out)
    assert len(lines) == 7 and lines[-1]["task_id"] == "toss-03" and lines[-1]["error"] is None
    summary = json.loads((out / "summary.json").read_text())["toss"]
    assert summary["episodes"] == 6 and summary["errors"] == 0


def test_the_command_line_defaults_are_the_configuration_models_defaults():
    """Declared once, in pydantic: `--help` shows what a config built without the option holds."""
    from click.testing import CliRunner

    from icprl_core.bench import BenchConfig
    from icprl_core.cli import cli
    from icprl_core.curate import CurateConfig
    from icprl_core.models import SearchConfig

    homes = {"bench": [BenchConfig(envs=["x"]), BenchConfig(envs=["x"]).agent, SearchConfig()],
             "curate": [CurateConfig(envs=["x"])]}
    for command, configs in homes.items():
        params = {p.name: p for p in cli.get_command(None, command).params}
        checked = 0
        for config in configs:
            for field, value in config.model_dump().items():
                if field in params and params[field].default is not None and not params[field].multiple:
                    assert params[field].default == value, (command, field)
                    checked += 1
        assert checked >= (13 if command == "bench" else 3)
        shown = CliRunner().invoke(cli, [command, "--help"]).output
        assert "[default: 32; x>=1]" in shown if command == "bench" else "[default: 16; x>=1]" in shown
