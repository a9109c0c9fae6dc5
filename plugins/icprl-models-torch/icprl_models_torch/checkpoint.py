"""Checkpoints: `config.json` (the network's config and where the weights came from) beside `model.safetensors`.

Shipped checkpoints live in `checkpoints/<name>/` of this package: `phyre-iphyre` (the paper's setup, the default)
and `all` (trained on the train splits of all six envs). `model=NAME` picks one by name, any other value is a folder.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

from safetensors.torch import load_file, save_file

from icprl_models_torch.model import Ensemble, ModelConfig, WorldModelNet, build

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
DEFAULT = "phyre-iphyre"


def shipped(name: str = DEFAULT) -> Path:
    """The folder of a checkpoint shipped inside this package."""
    return Path(str(resources.files("icprl_models_torch").joinpath("checkpoints", name)))


def shipped_names() -> list[str]:
    """The names of the checkpoints shipped inside this package."""
    root = Path(str(resources.files("icprl_models_torch").joinpath("checkpoints")))
    return sorted(p.name for p in root.iterdir() if (p / WEIGHTS).exists())


def resolve(model: str | Path | None) -> Path:
    """The folder of `model`: the default when None, a shipped checkpoint by its name (a bare name, no path
    separator: `./all` is the folder `all`), else the path itself."""
    if model is None:
        return shipped()
    text = str(model)
    if "/" not in text and "\\" not in text and text in shipped_names():
        return shipped(text)
    return Path(model)


def save(net: WorldModelNet | Ensemble, folder: Path, meta: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(folder / WEIGHTS))
    (folder / CONFIG).write_text(json.dumps({"model": net.config.model_dump(), **meta}, indent=2) + "\n")


def load(folder: Path) -> tuple[WorldModelNet | Ensemble, dict[str, Any]]:
    folder = Path(folder)
    if not (folder / WEIGHTS).exists() or not (folder / CONFIG).exists():
        raise FileNotFoundError(f"{folder}: not a torch world-model checkpoint (needs {CONFIG} and {WEIGHTS}; "
                                f"shipped by name: {', '.join(shipped_names())})")
    meta = json.loads((folder / CONFIG).read_text())
    net = build(ModelConfig.model_validate(meta.get("model", {})))
    net.load_state_dict(load_file(str(folder / WEIGHTS)))
    net.eval()
    return net, meta
