"""The torch world model: learns a learnable task, is stochastic under temperature, batches, loads safely."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from icprl_core.models import BenchmarkProtocol, DecisionRequest, Observation, PromptPieces, WorldModelQuery
from icprl_core.plugins import RegistryError, registry
from icprl_models_torch import checkpoint, world_model
from icprl_models_torch.model import ModelConfig, WorldModelNet, expected_p, sample_p
from icprl_models_torch.train import Tensors, auroc, curate_command, evaluate, load_datasets, train_world_model
from icprl_models_torch.world_model import TorchWorldModel

GRID = 2


def dot_image(cell: int) -> np.ndarray:
    """A 64×64 scene with a red dot in one of GRID×GRID cells."""
    img = np.full((64, 64, 3), 255, np.uint8)
    r, c = divmod(cell, GRID)
    size = 64 // GRID
    top, left = r * size + size // 2 - 5, c * size + size // 2 - 5
    img[top : top + 10, left : left + 10] = (220, 30, 30)
    return img


def write_dataset(folder: Path, tasks: int, seed: int, env: str = "dots", one_task: bool = False) -> Path:
    """An icprl-wm-v1 dataset where an action solves when it names a cell of the dot's row (what succeeds depends on
    both the scene and the action); task ids are the seed and the task's number, so datasets of two seeds share none.
    `one_task`: every scene is a decision state of one task (the seed), as `icprl curate --states solutions` writes."""
    rng = np.random.default_rng(seed)
    (folder / "images").mkdir(parents=True)
    (folder / "manifest.json").write_text(json.dumps({"format": "icprl-wm-v1"}))
    lines = []
    for t in range(tasks):
        cell = int(rng.integers(GRID * GRID))
        Image.fromarray(dot_image(cell)).save(folder / "images" / f"{t}.png")
        row = cell // GRID
        right = [c for c in range(GRID * GRID) if c // GRID == row]
        wrong = [c for c in range(GRID * GRID) if c // GRID != row]
        for i, action in enumerate([int(rng.choice(right)), int(rng.choice(wrong))]):
            lines.append(json.dumps({
                "id": f"{env}/{seed}-{t}/{i}", "env": env, "task_id": str(seed) if one_task else f"{seed}-{t}",
                "action_text": f"Cell: {action + 1}",
                "label": int(action // GRID == row), "progress": 0.0, "events": [], "annotation": "", "observation_text": "",
                "initial": f"images/{t}.png", "annotated": f"images/{t}.png", "frames": [],
            }))
    (folder / "examples.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def query(image, text, temperature=0.0, seed=0, observation=None, env="dots"):
    pieces = PromptPieces(system="", task="", action_format="", vla_template="", wm_template="")
    obs = observation or Observation(image=image, annotated=image, text="")
    request = DecisionRequest(env=env, task_id="0", observation=obs, attempt=1, seed=0,
                              protocol=BenchmarkProtocol(name="dots", max_attempts=1, prompts=pieces))
    return WorldModelQuery(request=request, action_text=text, temperature=temperature, seed=seed)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("wm")
    data = write_dataset(root / "train", 120, 0)
    heldout = write_dataset(root / "heldout", 40, 1)
    figures = train_world_model(data, root / "model", epochs=25, lr=3e-3, batch_size=16, seed=0, threads=1,
                                heldout_data=str(heldout), image_size=32, channels=16, text_dim=32, hidden=64)
    return root / "model", figures


def test_training_learns_a_learnable_task_and_saves_safetensors_with_a_card(trained):
    folder, figures = trained
    assert figures["heldout"]["auroc"] > 0.8
    assert (folder / "model.safetensors").exists() and "AUROC" in (folder / "model_card.md").read_text()
    meta = json.loads((folder / "config.json").read_text())
    assert meta["figures"]["heldout"]["examples"] == 80


def test_each_decision_state_of_a_task_is_seen_with_its_own_image(tmp_path):
    data = write_dataset(tmp_path / "train", 120, 0, one_task=True)
    heldout = write_dataset(tmp_path / "heldout", 40, 1, one_task=True)
    figures = train_world_model(data, tmp_path / "model", epochs=25, lr=3e-3, batch_size=16, seed=0, threads=1,
                                heldout_data=str(heldout), image_size=32, channels=16, text_dim=32, hidden=64)
    assert figures["heldout"]["auroc"] > 0.8  # one image per task would leave the row unknowable (AUROC 0.5)


def test_greedy_is_deterministic_and_temperature_gives_a_spread(trained, tmp_path):
    wm = TorchWorldModel(model=str(trained[0]))
    image = dot_image(1)
    greedy = [wm.predict([query(image, "Cell: 2")])[0].p_succ for _ in range(3)]
    assert len(set(greedy)) == 1
    checkpoint.save(WorldModelNet(ModelConfig(channels=8)), tmp_path / "untrained", {})
    unsure = TorchWorldModel(model=str(tmp_path / "untrained"))  # an uncertain model: its samples must spread
    hot = [p.p_succ for p in unsure.predict([query(image, "Cell: 3", 1.0, seed=s) for s in range(40)])]
    assert len(set(hot)) > 3 and all(0.0 <= p <= 1.0 for p in hot)
    assert hot == [p.p_succ for p in unsure.predict([query(image, "Cell: 3", 1.0, seed=s) for s in range(40)])]


def test_a_query_answer_does_not_depend_on_its_batch(trained):
    wm = TorchWorldModel(model=str(trained[0]))
    obs = Observation(image=dot_image(2), annotated=dot_image(2), text="")
    batch = [query(None, f"Cell: {c}", 0.7, seed=c, observation=obs) for c in range(1, 5)]
    together = [p.p_succ for p in wm.predict(batch)]
    alone = [TorchWorldModel(model=str(trained[0])).predict([q])[0].p_succ for q in batch]  # nothing remembered
    assert together == alone  # the same bits (bin_logits' passes of ROWS rows)


def test_an_observation_s_answers_are_remembered_not_recomputed(trained, monkeypatch):
    wm = TorchWorldModel(model=str(trained[0]))
    scenes = [Observation(image=dot_image(c), annotated=dot_image(c), text="") for c in range(GRID * GRID)]
    first = wm.predict([query(None, "Cell: 1", observation=scenes[0]), query(None, "Cell: 3", observation=scenes[0])])
    passes = []  # the pairs of each network computation
    compute = world_model.bin_logits
    monkeypatch.setattr(world_model, "bin_logits", lambda net, pairs, device: passes.append(len(pairs)) or
                        compute(net, pairs, device))
    again = Observation(image=dot_image(0), annotated=dot_image(0), text="")  # the same scene, a new object
    assert wm.predict([query(None, "Cell: 3", observation=again), query(None, "Cell: 1", observation=again)]) == \
        first[::-1]
    assert passes == []
    wm.predict([query(None, "Cell: 1", observation=scenes[1]), query(None, "Cell: 1", observation=again),
                query(None, "Cell: 2", observation=again)])
    assert passes == [2]  # only what was not asked before: the other scene's action and the new action
    wm.remember = 4
    wm.predict([query(None, "Cell: 4", observation=scenes[2])])  # 5 held: the least recently asked scene goes
    assert [len(answers) for answers in wm.remembered.values()] == [3, 1]


def test_sampling_follows_the_tempered_distribution():
    logits = torch.tensor([[0.0] * 10 + [5.0]])
    assert sample_p(logits, torch.tensor([0.0]), torch.tensor([0.3])).item() == pytest.approx(expected_p(logits).item())
    assert sample_p(logits, torch.tensor([0.1]), torch.tensor([0.5])).item() == 1.0


def test_auroc_by_hand():
    assert auroc(np.array([0.9, 0.8, 0.1]), np.array([1, 0, 0])) == 1.0
    assert auroc(np.array([0.5, 0.5]), np.array([1, 0])) == 0.5
    assert auroc(np.array([0.2, 0.9, 0.4, 0.4]), np.array([1, 0, 1, 0])) == pytest.approx(0.125)
    assert auroc(np.array([0.3]), np.array([1])) is None


def test_a_folder_that_is_not_a_checkpoint_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a torch world-model checkpoint"):
        TorchWorldModel(model=str(tmp_path))
    net = WorldModelNet(ModelConfig(channels=8))
    checkpoint.save(net, tmp_path / "ok", {})
    (tmp_path / "ok" / "model.safetensors").write_bytes(b"not safetensors")
    with pytest.raises(Exception):
        TorchWorldModel(model=str(tmp_path / "ok"))


def test_the_shipped_checkpoint_loads_and_answers():
    wm = TorchWorldModel()
    assert wm.meta["figures"]["heldout"]["auroc"] >= 0.75  # what the model card claims, as trained
    image = np.full((256, 256, 3), 255, np.uint8)
    p = wm.predict([query(image, "Cell: 27, Radius: 3")])[0].p_succ
    assert 0.0 <= p <= 1.0


SMALL = {"epochs": 2, "batch_size": 16, "seed": 0, "threads": 1, "image_size": 32, "channels": 8, "text_dim": 16,
         "hidden": 16}


def test_several_datasets_train_one_model_and_its_card_rebuilds_them(tmp_path):
    first, second = write_dataset(tmp_path / "a", 6, 0, env="dots"), write_dataset(tmp_path / "b", 4, 1, env="pips")
    heldout = write_dataset(tmp_path / "h", 3, 2, env="pips")
    figures = train_world_model(first, tmp_path / "model", more_data=f"{second}", heldout_data=str(heldout), **SMALL)
    assert figures["train_examples"] == 20 and figures["train_by_env"] == {"dots": 12, "pips": 8}
    pips = figures["heldout"]["by_env"]["pips"]
    assert pips["examples"] == 6 and pips["majority_accuracy"] == 0.5 and pips["constant_auroc"] == 0.5
    card = (tmp_path / "model" / "model_card.md").read_text()
    assert f"--data {first} --out {tmp_path / 'model'} --option more_data={second} --option heldout_data={heldout}" in card
    assert card.count("icprl curate") == 3 and "| pips | 6 | 3 |" in card


def test_a_list_of_datasets_is_accepted_as_the_cli_comma_text_is(tmp_path):
    first, second, third = (write_dataset(tmp_path / n, 3, s) for s, n in enumerate("abc"))
    figures = train_world_model(first, tmp_path / "model", more_data=[str(second), str(third)], **SMALL)
    assert figures["train_examples"] + figures["heldout"]["examples"] == 18


def test_a_missing_dataset_is_one_line_on_the_command_line(tmp_path):
    from click.testing import CliRunner

    from icprl_core.cli import cli

    data = write_dataset(tmp_path / "a", 3, 0)
    result = CliRunner().invoke(cli, ["train-wm", "--data", str(data), "--out", str(tmp_path / "m"),
                                      "--option", f"more_data={tmp_path / 'nope'}"])
    assert result.exit_code == 1
    assert result.output.strip() == (f"Error: {tmp_path / 'nope'}: not a curated dataset (no manifest.json; "
                                      "make it with icprl curate)")
    assert not (tmp_path / "m").exists()


def test_a_task_given_twice_or_held_out_and_trained_on_is_refused(tmp_path):
    data = write_dataset(tmp_path / "a", 3, 0)
    copy = write_dataset(tmp_path / "b", 3, 0)  # the same seed: the same task ids
    with pytest.raises(ValueError, match=r"task dots 0-0 is in both .*a and .*b: give each task once"):
        train_world_model(data, tmp_path / "m", more_data=str(copy), **SMALL)
    with pytest.raises(ValueError, match=r"3 held-out tasks are in the training data too \(first: dots 0-0\)"):
        train_world_model(data, tmp_path / "m", heldout_data=str(copy), **SMALL)


@pytest.mark.parametrize("name", ["all/recipe", "all/sampled-phyre", "all/grown", "all-ensemble"])
def test_the_all_env_networks_load_by_name_and_their_cards_give_every_env(name):
    assert checkpoint.shipped_names() == ["all", "all-ensemble", "phyre-iphyre"]
    wm = TorchWorldModel(model=name)
    assert wm.path == checkpoint.shipped(name.split("/")[0]).joinpath(*name.split("/")[1:])
    assert TorchWorldModel().path == checkpoint.shipped("phyre-iphyre")  # the default is unchanged
    envs = ["angrybirds", "cutrope", "iphyre", "kinetix", "phyre", "pooltool"]
    figures = wm.meta["figures"]
    assert sorted(figures["train_by_env"]) == envs and sorted(figures["heldout"]["by_env"]) == envs
    card = (wm.path / "model_card.md").read_text()
    for env in envs:
        auc = figures["heldout"]["by_env"][env]["auroc"]
        assert f"| {env} | " in card and f"{auc:.3f}" in card
    rebuild = [line for line in card.splitlines() if line.startswith("icprl ")]
    order = ["phyre", "iphyre", "pooltool", "kinetix", "angrybirds", "cutrope"]
    assert [line.split()[3] for line in rebuild[:12]] == order * 2  # icprl curate --env E --split S ...
    assert [line.split()[5] for line in rebuild[:12]] == ["train"] * 6 + ["test"] * 6
    assert rebuild[12].startswith("icprl train-wm --backend torch") and len(rebuild) == 13
    assert sum(f.stat().st_size for f in wm.path.iterdir()) < 5_000_000
    image = np.full((256, 256, 3), 255, np.uint8)
    p = wm.predict([query(image, "[cut_pin(id=1)]")])[0].p_succ
    assert 0.0 <= p <= 1.0


def test_the_shipped_ensemble_s_first_member_is_the_all_recipe_network_and_its_card_gives_each_member():
    single, ensemble = TorchWorldModel(model="all/recipe"), TorchWorldModel(model="all-ensemble")
    assert len(ensemble.net.members) == 3 and ensemble.net.config.model_copy(update={"members": 1}) == single.net.config
    first = ensemble.net.members[0].state_dict()
    assert all(torch.equal(v, first[k]) for k, v in single.net.state_dict().items())
    figures = ensemble.meta["figures"]
    assert figures["members_heldout"][0]["by_env"] == single.meta["figures"]["heldout"]["by_env"]
    card = (ensemble.path / "model_card.md").read_text()
    assert "--option members=3" in card and "(members: " in card


def test_an_unknown_checkpoint_name_says_which_names_are_shipped(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope: not a torch world-model checkpoint .*shipped by name: all, "
                                                r"all-ensemble, phyre-iphyre"):
        TorchWorldModel(model="nope")
    checkpoint.save(WorldModelNet(ModelConfig(channels=8)), tmp_path / "all", {})
    assert TorchWorldModel(model=str(tmp_path / "all")).path == tmp_path / "all"  # a path is a path


def test_a_negative_remember_is_one_line_from_the_registry():
    with pytest.raises(RegistryError, match=r"^world model .torch.: .*remember must be non-negative, got -1"):
        registry().build("world_models", "torch", remember=-1)


def test_the_registry_s_world_model_is_one_per_checkpoint_and_options_while_held(tmp_path):
    """What lets the policy `torch` share a run's world model `torch` (test_torch_policy): the same checkpoint files
    and options give the same object; other options, or the checkpoint written again, another."""
    folder = tmp_path / "m"
    checkpoint.save(WorldModelNet(ModelConfig(channels=8)), folder, {})
    first = registry().build("world_models", "torch", model=str(folder))
    assert registry().build("world_models", "torch", model=str(folder)) is first
    assert registry().build("world_models", "torch", model=str(folder), remember=8) is not first
    assert registry().build("world_models", "torch", model=str(folder), threads=2) is not first
    checkpoint.save(WorldModelNet(ModelConfig(channels=4)), folder, {})  # trained again into the same folder
    again = registry().build("world_models", "torch", model=str(folder))
    assert again is not first and again.net.config.channels == 4
    assert TorchWorldModel(model=str(folder)) is not again  # built by hand: a world model of its own


@pytest.mark.parametrize("kind, options, message", [
    ("world_models", {"threads": "two"}, "threads must be an integer, got 'two'"),
    ("world_models", {"remember": "1e3"}, "remember must be an integer, got '1e3'"),
    ("policies", {"candidates": "many"}, "candidates must be an integer, got 'many'"),
])
def test_an_option_that_is_not_an_integer_is_one_line_naming_it(kind, options, message):
    with pytest.raises(RegistryError, match=message) as refused:
        registry().build(kind, "torch", **options)
    assert "\n" not in str(refused.value)


def test_action_decimals_round_only_the_named_envs_numbers():
    from icprl_models_torch.world_model import query_text

    plan = '[{"time": 0.15, "index": 1}, {"time": 12.35, "index": 0}, {"time": 3.4, "index": 2}]'
    assert query_text("iphyre", plan, {"iphyre": 1}) == ('iphyre: [{"time": 0.1, "index": 1}, {"time": 12.3, '
                                                         '"index": 0}, {"time": 3.4, "index": 2}]')
    assert query_text("angrybirds", "[shoot(angle=10, power=0.85)]", {"iphyre": 1}).endswith("power=0.85)]")
    assert query_text("iphyre", plan) == f"iphyre: {plan}"


def test_a_model_reading_the_state_text_trains_answers_and_records_its_options(tmp_path):
    data = write_dataset(tmp_path / "a", 6, 0)
    options = {**SMALL, "state_length": 32, "action_decimals": {"dots": 0}, "env_balance": 0.5}
    train_world_model(data, tmp_path / "model", **options)
    wm = TorchWorldModel(model=str(tmp_path / "model"))
    assert wm.net.config.state_length == 32 and wm.net.config.action_decimals == {"dots": 0}
    assert """--option 'action_decimals={"dots": 0}'""" in (tmp_path / "model" / "model_card.md").read_text()
    p = wm.predict([query(dot_image(0), "Cell: 1")])[0].p_succ
    assert 0.0 <= p <= 1.0


def test_two_checkpoints_of_the_torch_world_model_read_apart_in_the_report(tmp_path):
    """Both agents are `mock + torch (perturbation)` but for their `model` option: the tables name it."""
    from icprl_core.bench import BenchConfig, run_bench
    from icprl_core.models import AgentConfig, SearchConfig
    from icprl_core.report import merge_report

    def bench(out, **options):
        agent = AgentConfig(world_model="torch", world_model_options=options, search=SearchConfig(samples=4))
        run_bench(BenchConfig(envs=["iphyre"], tasks=1, agent=agent), out)
        return out

    runs = [bench(tmp_path / "default"), bench(tmp_path / "all", model="all")]
    assert "| mock | torch (perturbation) |" in (runs[0] / "summary.md").read_text()
    assert json.loads((runs[1] / "summary.json").read_text())["iphyre"]["models"] == {"world_model": "all"}
    table, _ = merge_report(runs, tmp_path / "report", group_by=r"\d+")
    text = table.read_text()
    assert "| mock | torch (perturbation) |" in text and "| mock | torch[all] (perturbation) |" in text
    assert "| mock + torch (perturbation) | iphyre |" in text and "| mock + torch[all] (perturbation) | iphyre |" in text


def test_a_run_is_not_resumed_with_a_checkpoint_retrained_under_its_path(tmp_path):
    """The same command, the same `model=DIR`, other weights in DIR: resuming would mix two world models' records. A
    byte-identical copy of the weights (a card rewritten beside them) continues."""
    import shutil

    from icprl_core.bench import BenchConfig, BenchError, run_bench
    from icprl_core.models import AgentConfig, SearchConfig

    folder = tmp_path / "ckpt"
    shutil.copytree(checkpoint.shipped("phyre-iphyre"), folder)
    agent = AgentConfig(world_model="torch", world_model_options={"model": str(folder)}, search=SearchConfig(samples=4))
    config, out = BenchConfig(envs=["iphyre"], tasks=1, agent=agent), tmp_path / "run"
    run_bench(config, out)
    recorded = json.loads((out / "provenance.json").read_text())["world_models:torch"]
    assert recorded["fingerprint"] == checkpoint.digest("phyre-iphyre")
    (folder / "model_card.md").write_text("rewritten\n")
    run_bench(config, out, resume=True)
    shutil.copy(checkpoint.shipped("all") / "recipe" / checkpoint.WEIGHTS, folder / checkpoint.WEIGHTS)
    with pytest.raises(BenchError, match=r"began with other components \(world model torch: what its options "
                                         r"resolve to changed \("):
        run_bench(config, out, resume=True)


def test_the_card_s_curate_line_rebuilds_the_dataset_s_configuration(tmp_path):
    pytest.importorskip("icprl_envs_kinetix")
    from click.testing import CliRunner

    from icprl_core.cli import cli

    first, again = tmp_path / "first", tmp_path / "again"
    args = ["--env", "kinetix", "--tasks", "1", "--cap", "2", "--solving", "sampled", "--samples", "50", "--states",
            "solutions", "--seed", "3", "--no-frames"]
    assert CliRunner().invoke(cli, ["curate", *args, "--out", str(first)]).exit_code == 0
    line = curate_command(str(again), json.loads((first / "manifest.json").read_text()))
    assert line.startswith("icprl curate ")
    assert CliRunner().invoke(cli, line.split()[1:]).exit_code == 0
    assert (again / "manifest.json").read_text() == (first / "manifest.json").read_text()
    assert (again / "examples.jsonl").read_text() == (first / "examples.jsonl").read_text()


def test_an_ensemble_s_members_are_the_single_seeds_models_and_it_answers_their_mean(tmp_path):
    data, heldout = write_dataset(tmp_path / "train", 12, 0), write_dataset(tmp_path / "heldout", 6, 1)
    options = {**SMALL, "heldout_data": str(heldout)}
    singles = [train_world_model(data, tmp_path / f"seed{s}", **{**options, "seed": s}) for s in (0, 1)]
    figures = train_world_model(data, tmp_path / "ensemble", **{**options, "members": 2})
    ensemble = TorchWorldModel(model=str(tmp_path / "ensemble"))
    for i, member in enumerate(ensemble.net.members):
        alone = TorchWorldModel(model=str(tmp_path / f"seed{i}")).net
        assert all(torch.equal(a, b) for a, b in zip(member.state_dict().values(), alone.state_dict().values()))
    assert [f["auroc"] for f in figures["members_heldout"]] == [s["heldout"]["auroc"] for s in singles]
    asked = [query(dot_image(c), f"Cell: {a}") for c in range(GRID * GRID) for a in range(1, GRID * GRID + 1)]
    means = np.mean([[p.p_succ for p in TorchWorldModel(model=str(tmp_path / f"seed{s}")).predict(asked)]
                     for s in (0, 1)], axis=0)
    assert [p.p_succ for p in ensemble.predict(asked)] == pytest.approx(means, abs=1e-5)
    card = (tmp_path / "ensemble" / "model_card.md").read_text()
    assert "members' AUROC" in card and "seeds 0..1" in card and "--option members=2" in card


def test_an_ensemble_of_no_members_is_one_line_on_the_command_line(tmp_path):
    from click.testing import CliRunner

    from icprl_core.cli import cli

    data = write_dataset(tmp_path / "a", 6, 0)
    result = CliRunner().invoke(cli, ["train-wm", "--data", str(data), "--out", str(tmp_path / "m"),
                                      "--option", "members=0"])
    assert result.exit_code == 1
    assert result.output.strip() == "Error: members: Input should be greater than or equal to 1"
    assert not (tmp_path / "m").exists()


def routed(folder: Path, routes: dict, nets: dict[str, WorldModelNet]) -> Path:
    """A routed checkpoint of the given networks (untrained ones from different seeds answer differently)."""
    for name, net in nets.items():
        checkpoint.save(net, folder / name, {})
    (folder / "routes.json").write_text(json.dumps(routes))
    return folder


def untrained(seed: int, channels: int = 8) -> WorldModelNet:
    torch.manual_seed(seed)
    return WorldModelNet(ModelConfig(channels=channels, image_size=32))


def test_a_routed_checkpoint_answers_each_env_with_its_network_in_any_batch(tmp_path):
    folder = routed(tmp_path / "r", {"routes": {"dots": "for-dots"}, "default": "rest"},
                    {"for-dots": untrained(1), "rest": untrained(2)})
    wm = TorchWorldModel(model=str(folder))
    assert type(wm.net).__name__ == "Routed" and wm.meta["routes"] == {"dots": "for-dots"}
    obs = Observation(image=dot_image(1), annotated=dot_image(1), text="")
    mixed = [query(None, f"Cell: {c}", observation=obs, env=env) for c in (1, 2) for env in ("dots", "squares")]
    answers = [p.p_succ for p in wm.predict(mixed)]
    for name, env in (("for-dots", "dots"), ("rest", "squares")):
        alone = TorchWorldModel(model=str(folder / name)).predict([q for q in mixed if q.request.env == env])
        assert [a for a, q in zip(answers, mixed) if q.request.env == env] == [p.p_succ for p in alone]
    assert answers[0] != answers[1]  # the same scene and action, two envs, two networks


def test_a_routed_checkpoint_is_evaluated_per_env_by_the_network_that_serves_it(tmp_path):
    folder = routed(tmp_path / "r", {"routes": {"dots": "for-dots"}, "default": "rest"},
                    {"for-dots": untrained(1), "rest": untrained(2)})
    datasets = load_datasets([write_dataset(tmp_path / "dots", 6, 0), write_dataset(tmp_path / "sq", 6, 1, env="sq")])
    net, meta = checkpoint.load(folder)
    figures = evaluate(net, Tensors(datasets, net.config))["by_env"]
    for name, env in (("for-dots", "dots"), ("rest", "sq")):
        member = checkpoint.load(folder / name)[0]
        assert figures[env] == evaluate(member, Tensors(datasets, member.config))["by_env"][env]
    assert set(meta["members"]) == {"for-dots", "rest"}


@pytest.mark.parametrize("routes, nets, message", [
    ({"routes": {"dots": "../elsewhere"}, "default": "rest"}, {"rest": 8},
     r"routes.json: routes.dots: String should match pattern"),
    ({"route": {"dots": "rest"}, "default": "rest"}, {"rest": 8},
     r"routes.json: route: Extra inputs are not permitted"),
    ({"routes": {"dots": "wide"}, "default": "rest"}, {"rest": 8, "wide": 16},
     r"routed networks must read the same inputs: wide and rest have different configs"),
    ({"routes": {"dots": "gone"}, "default": "rest"}, {"rest": 8}, r"gone: not a torch world-model checkpoint"),
])
def test_a_wrong_routed_checkpoint_is_one_line_from_the_registry(tmp_path, routes, nets, message):
    folder = routed(tmp_path / "r", routes, {name: untrained(0, channels) for name, channels in nets.items()})
    with pytest.raises(RegistryError, match=r"^world model .torch.: .*" + message):
        registry().build("world_models", "torch", model=str(folder))


def test_a_routed_checkpoint_s_network_is_one_network(tmp_path):
    inner = routed(tmp_path / "r" / "inner", {"default": "rest"}, {"rest": untrained(0)})
    (tmp_path / "r" / "routes.json").write_text(json.dumps({"default": inner.name}))
    with pytest.raises(ValueError, match="a routed checkpoint's network is a checkpoint of one network"):
        checkpoint.load(tmp_path / "r")


def test_the_shipped_all_routes_phyre_and_kinetix_to_their_networks_and_its_card_gives_each_env():
    wm = TorchWorldModel(model="all")
    assert wm.meta["routes"] == {"phyre": "sampled-phyre", "kinetix": "grown"} and wm.meta["default"] == "recipe"
    assert checkpoint.resolve("all/recipe") == checkpoint.shipped("all") / "recipe"
    members = wm.meta["members"]
    assert members["sampled-phyre"]["curation"]["wm-train/phyre-sampled"]["solving"] == "sampled"
    assert members["sampled-phyre"]["options"] == members["recipe"]["options"]  # the recipe, but for its data
    card = (wm.path / "model_card.md").read_text()
    for env in ["angrybirds", "cutrope", "iphyre", "kinetix", "phyre", "pooltool"]:
        name = wm.meta["routes"].get(env, "recipe")
        auc = members[name]["figures"]["heldout"]["by_env"][env]["auroc"]
        assert f"| {env} | `{name}` | {auc:.3f} |" in card
    rebuild = [line for line in card.splitlines() if line.startswith("icprl ")]
    assert [line for line in rebuild if line.startswith("icprl train-wm")] == [
        line for m in ("recipe", "sampled-phyre", "grown") for line in
        (wm.path / m / "model_card.md").read_text().splitlines() if line.startswith("icprl train-wm")]
    assert set(rebuild) >= {line for line in (wm.path / "grown" / "model_card.md").read_text().splitlines()
                            if line.startswith("icprl curate")}
    assert members["grown"]["options"] == members["recipe"]["options"]
    assert members["grown"]["curation"]["wm-grown/kinetix"]["env_options"] == {
        "kinetix": {"task_file": "wm-grown/kinetix-levels.json.gz"}}
