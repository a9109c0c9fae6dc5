"""Checkpoints: `config.json` (the network's config and where the weights came from) beside `model.safetensors`."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

from safetensors.torch import load_file, save_file

from icprl_models_torch.model import ModelConfig, WorldModelNet

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
DEFAULT = "phyre-iphyre"


def shipped(name: str = DEFAULT) -> Path:
    """The folder of a checkpoint shipped inside this package."""
    return Path(str(resources.files("icprl_models_torch").joinpath("checkpoints", name)))


def save(net: WorldModelNet, folder: Path, meta: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(folder / WEIGHTS))
    (folder / CONFIG).write_text(json.dumps({"model": net.config.model_dump(), **meta}, indent=2) + "\n")


def load(folder: Path) -> tuple[WorldModelNet, dict[str, Any]]:
    folder = Path(folder)
    if not (folder / WEIGHTS).exists() or not (folder / CONFIG).exists():
        raise FileNotFoundError(f"{folder}: not a torch world-model checkpoint (needs {CONFIG} and {WEIGHTS})")
    meta = json.loads((folder / CONFIG).read_text())
    net = WorldModelNet(ModelConfig.model_validate(meta.get("model", {})))
    net.load_state_dict(load_file(str(folder / WEIGHTS)))
    net.eval()
    return net, meta
