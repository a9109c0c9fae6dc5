"""The torch world model: learns a learnable task, is stochastic under temperature, batches, loads safely."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from icprl_core.models import BenchmarkProtocol, DecisionRequest, Observation, PromptPieces, WorldModelQuery
from icprl_models_torch import checkpoint
from icprl_models_torch.model import ModelConfig, WorldModelNet, expected_p, sample_p
from icprl_models_torch.train import auroc, train_world_model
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


def write_dataset(folder: Path, tasks: int, seed: int) -> Path:
    """An icprl-wm-v1 dataset where an action solves when it names a cell of the dot's row (what succeeds depends on
    both the scene and the action)."""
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
                "id": f"dots/{t}/{i}", "env": "dots", "task_id": str(t), "action_text": f"Cell: {action + 1}",
                "label": int(action // GRID == row), "progress": 0.0, "events": [], "annotation": "", "observation_text": "",
                "initial": f"images/{t}.png", "annotated": f"images/{t}.png", "frames": [],
            }))
    (folder / "examples.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def query(image, text, temperature=0.0, seed=0, observation=None):
    pieces = PromptPieces(system="", task="", action_format="", vla_template="", wm_template="")
    obs = observation or Observation(image=image, annotated=image, text="")
    request = DecisionRequest(env="dots", task_id="0", observation=obs, attempt=1, seed=0,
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
    alone = [wm.predict([q])[0].p_succ for q in batch]
    assert together == pytest.approx(alone, abs=1e-5)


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
