"""benchmarks/torch_validation_share.py as a user runs it: a tiny recipe of two envs' real curated data, its first
train tasks of one env held out of every model it trains and compared on, and its refusals before any training."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("icprl_models_torch")
pytest.importorskip("icprl_envs_cutrope")

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "torch_validation_share.py"
HELD = 2


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """wm-train/cutrope and wm-train/iphyre, two more curations of cutrope, and a tiny model trained on the first two."""
    from click.testing import CliRunner

    from icprl_core.cli import cli
    from icprl_models_torch.train import train_world_model

    root = tmp_path_factory.mktemp("validation")
    for env, seed, folder in (("cutrope", 0, "wm-train"), ("iphyre", 0, "wm-train"), ("cutrope", 1, "wm-alt"),
                              ("cutrope", 2, "wm-other")):
        args = ["curate", "--env", env, "--split", "train", "--tasks", "6" if env == "cutrope" else "2",
                "--cap", "2", "--seed", str(seed), "--no-frames", "--out", str(root / folder / env)]
        assert CliRunner().invoke(cli, args).exit_code == 0
    here = os.getcwd()
    os.chdir(root)  # the recipe names its datasets relative to where it was trained, as the shipped cards do
    try:
        train_world_model(Path("wm-train/cutrope"), root / "tiny", more_data="wm-train/iphyre", epochs=1, channels=4,
                          hidden=8, text_dim=8, image_size=32, threads=1)
    finally:
        os.chdir(here)
    return root


def run(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--root", str(root), "--env", "cutrope", "--tasks", str(HELD),
                           "--model", str(root / "tiny"), *args], capture_output=True, text=True, timeout=600)


def test_the_held_out_tasks_are_in_no_model_s_training_and_every_model_is_compared_on_them(root):
    from icprl_core.plugins import registry

    env = registry().make_environment("cutrope")
    held = set(env.task_ids("train")[:HELD])
    out = root / "out"
    done = run(root, "--variant", "small:channels=2", "--variant", "alt:data.cutrope=wm-alt/cutrope",
               "--agents", "mock,torch,torch:temperature=0", "--runs", "1", "--workers", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith(f"cutrope: the first {HELD} train tasks held out")
    header = next(i for i, line in enumerate(lines) if line.lstrip().startswith("examples of"))
    assert [cell.strip() for cell in lines[header].split("|")[1:]] == ["recipe", "small", "alt"]
    table = lines[header + 1 : next(i for i, line in enumerate(lines) if line.startswith("agents on"))]
    assert [line.split()[0] for line in table] == ["recipe,small", "alt"]  # each curation of the held-out tasks
    assert all(len(line.split("|")) == 4 for line in table)  # ... with every model's AUROC on it
    agents = [line.split("%")[0].rsplit(None, 1)[0].strip() for line in lines if line.endswith(("@1", "@2"))]
    assert agents == ["mock", *(f"{label} ({name})" for label in ("torch", "torch:temperature=0")
                                for name in ("recipe", "small", "alt"))]
    cold = json.loads((out / "runs" / "torch:temperature=0" / "alt" / "config.json").read_text())["agent"]
    assert cold["policy_options"] == {"model": str(out / "models" / "alt"), "temperature": 0}
    for name in ("recipe", "small", "alt"):
        config = json.loads((out / "models" / name / "config.json").read_text())
        fit = [Path(p) for p in [config["data"], *config["more_data"]] if "fit" in p]
        assert len(fit) == 1
        trained_on = {json.loads(line)["task_id"] for line in (fit[0] / "examples.jsonl").read_text().splitlines()}
        held_out = {json.loads(line)["task_id"]
                    for line in (Path(config["heldout_data"]) / "examples.jsonl").read_text().splitlines()}
        assert trained_on and not trained_on & held and held_out and held_out <= held
    assert json.loads((out / "models" / "small" / "config.json").read_text())["model"]["channels"] == 2
    weights = {name: (out / "models" / name / "model.safetensors").stat().st_mtime_ns for name in ("recipe", "small")}
    again = run(root, "--variant", "small:channels=2", "--agents", "", "--out", str(out))
    assert again.returncode == 0, again.stderr  # a model of the same recipe is not trained again
    assert {name: (out / "models" / name / "model.safetensors").stat().st_mtime_ns for name in weights} == weights


def test_an_out_reused_with_another_variant_keeps_each_curation_s_share_apart(root):
    """An --out of an earlier invocation, run again with a variant of another curation in the same place of the list:
    each curation's held-out and fit examples stay its own, with its own images (they were written over, under the
    first curation's images, and the first variant's model then counted as trained on them)."""
    out = root / "reused"
    for variant in ("alt:data.cutrope=wm-alt/cutrope", "other:data.cutrope=wm-other/cutrope"):
        done = run(root, "--variant", variant, "--agents", "", "--out", str(out))
        assert done.returncode == 0, done.stderr
    for name, source in (("alt", "wm-alt"), ("other", "wm-other")):
        config = json.loads((out / "models" / name / "config.json").read_text())
        fit = next(Path(p) for p in [config["data"], *config["more_data"]] if "fit" in p)
        for share in (fit, Path(config["heldout_data"])):
            assert (share / "images").resolve() == (root / source / "cutrope" / "images").resolve()
            wanted = [line for line in (root / source / "cutrope" / "examples.jsonl").read_text().splitlines()
                      if line in (share / "examples.jsonl").read_text().splitlines()]
            assert wanted == (share / "examples.jsonl").read_text().splitlines()


def test_a_task_file_s_train_split_is_the_validation_set_and_the_agents_play_it(root, tmp_path):
    """--env-option task_file=F: the held-out tasks are F's train split, here two train levels past the ones the
    recipe curated, so no recipe loses data, its row says it has none of them, and the agents play F's levels."""
    import gzip

    from icprl_envs_cutrope.tasks import read_task_set

    shipped = read_task_set(None)
    later = [level for level in shipped.train_levels if level.id.endswith("-03")][:HELD]  # not in the first 6
    ids = {level.id for level in later}
    train_ids = {level.id for level in shipped.train_levels}
    kept = [s for s in shipped.solutions if s.level_id not in train_ids or s.level_id in ids]
    task_file = tmp_path / "validation.json.gz"
    task_file.write_bytes(gzip.compress(type(shipped)(levels=shipped.levels, train_levels=later,
                                                      solutions=kept).model_dump_json().encode()))
    out = tmp_path / "out"
    done = run(root, "--env-option", f"task_file={task_file}", "--agents", "mock", "--runs", "1", "--workers", "1",
               "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "  recipe                       0: its data has none of the held-out tasks" in done.stdout.splitlines()
    config = json.loads((out / "models" / "recipe" / "config.json").read_text())
    assert config["heldout_data"] is None
    episodes = (out / "runs" / "mock" / "episodes.jsonl").read_text().splitlines()
    played = {json.loads(line)["task_id"] for line in episodes}
    assert played == ids
    bench = json.loads((out / "runs" / "mock" / "config.json").read_text())
    assert bench["env_options"] == {"cutrope": {"task_file": str(task_file)}}


def test_each_agent_row_gives_its_runs_spread(root):
    out = root / "spread"
    done = run(root, "--agents", "mock", "--runs", "2", "--workers", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    row = next(line for line in done.stdout.splitlines() if line.lstrip().startswith("mock "))
    summary = json.loads((out / "runs" / "mock" / "summary.json").read_text())["cutrope"]
    k = max(summary["success_rate_at"], key=int)
    spreads = [float(cell.split("±")[1].split()[0]) for cell in row.split(" / ")]
    assert spreads == [pytest.approx(100 * summary["success_rate_at_std"][key], abs=0.005) for key in ("1", k)]


def test_several_seeds_train_each_recipe_at_each_and_print_the_agents_means(root):
    out = root / "seeds"
    done = run(root, "--seeds", "0,1", "--agents", "mock,torch", "--runs", "1", "--workers", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    header = next(line for line in lines if line.lstrip().startswith("examples of"))
    assert [cell.strip() for cell in header.split("|")[1:]] == ["recipe", "recipe s1"]
    assert [json.loads((out / "models" / m / "config.json").read_text())["seed"] for m in ("recipe", "recipe-seed1")] \
        == [0, 1]
    rows = {line.split("%")[0].rsplit(None, 1)[0].strip(): line for line in lines if line.endswith(("@1", "@2"))}
    assert list(rows) == ["mock", "torch (recipe)", "torch (recipe, seed 1)", "torch (recipe, mean of 2 seeds)"]

    def rate(label):
        return float(rows[label].split("%")[0].rsplit(None, 1)[1])
    assert rate("torch (recipe, mean of 2 seeds)") == pytest.approx(
        (rate("torch (recipe)") + rate("torch (recipe, seed 1)")) / 2, abs=0.01)
    twice = run(root, "--seeds", "1,1", "--agents", "", "--out", str(out))
    assert twice.returncode != 0 and "a seed given twice" in twice.stderr


@pytest.mark.parametrize("variant, message", [
    ("other:data.iphyre=wm-train/cutrope", "does not hold iphyre"),
    ("other:data.kinetix=wm-train/cutrope", "the recipe has no kinetix dataset to replace"),
    ("recipe:channels=2", "NAME not 'recipe'"),
    ("nobody", "expected NAME:KEY=VALUE"),
])
def test_a_wrong_variant_is_one_line_before_any_training(root, tmp_path, variant, message):
    done = run(root, "--variant", variant, "--agents", "", "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and message in done.stderr.splitlines()[-1]
    assert not (tmp_path / "out" / "models").exists()


@pytest.mark.parametrize("label, message", [
    ("torch:temperature", "expected KEY=VALUE, got 'temperature'"),
    (":temperature=0", "expected POLICY[:KEY=VALUE;...][+WORLD_MODEL[:KEY=VALUE;...]]"),
])
def test_a_wrong_agent_label_is_one_line_before_any_training(root, tmp_path, label, message):
    done = run(root, "--agents", f"mock,{label}", "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and message in done.stderr.splitlines()[-1]
    assert not (tmp_path / "out" / "models").exists()


def test_a_routed_checkpoint_is_refused_naming_its_networks(root, tmp_path):
    import shutil

    shutil.copytree(root / "tiny", tmp_path / "routed" / "net")
    (tmp_path / "routed" / "routes.json").write_text(json.dumps({"routes": {"cutrope": "net"}, "default": "net"}))
    done = subprocess.run([sys.executable, str(SCRIPT), "--root", str(root), "--env", "cutrope", "--tasks", "2",
                           "--model", str(tmp_path / "routed")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and done.stderr.splitlines()[-1].endswith(
        "routed is a routed checkpoint, a recipe per network (net): name one of its networks, "
        f"{tmp_path / 'routed'}/net say")
