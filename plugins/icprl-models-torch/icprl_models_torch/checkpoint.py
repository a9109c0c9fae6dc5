"""Checkpoints: `config.json` (the network's config and where the weights came from) beside `model.safetensors`; or
a routed one, `routes.json` beside such checkpoints in its subfolders, each serving the envs routes.json names
(model.Routed).

Shipped checkpoints live in `checkpoints/<name>/` of this package: `phyre-iphyre` (the paper's setup, the default),
`all` (routed: networks trained on the train splits of all six envs) and `all-ensemble`. `model=NAME` picks one by
name, `NAME/MEMBER` one network of a shipped routed checkpoint (`all/recipe`), any other value is a folder.
"""

from __future__ import annotations

import hashlib
import json
import re
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError
from safetensors.torch import load_file, save_file

from icprl_core.validation import first_error
from icprl_models_torch.model import Ensemble, ModelConfig, Routed, WorldModelNet, build

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
ROUTES = "routes.json"
DEFAULT = "phyre-iphyre"
MEMBER = r"^[A-Za-z0-9][A-Za-z0-9_-]*$"  # a subfolder of the routed checkpoint, never a path out of it
Member = Annotated[str, StringConstraints(pattern=MEMBER)]


class Routes(BaseModel):
    """routes.json: which subfolder's network serves which env (`routes`), and which serves the rest (`default`)."""

    model_config = ConfigDict(extra="forbid")
    routes: dict[str, Member] = Field(default_factory=dict)
    default: Member
    why: str = ""


def shipped(name: str = DEFAULT) -> Path:
    """The folder of a checkpoint shipped inside this package."""
    return Path(str(resources.files("icprl_models_torch").joinpath("checkpoints", name)))


def shipped_names() -> list[str]:
    """The names of the checkpoints shipped inside this package."""
    root = Path(str(resources.files("icprl_models_torch").joinpath("checkpoints")))
    return sorted(p.name for p in root.iterdir() if (p / WEIGHTS).exists() or (p / ROUTES).exists())


def resolve(model: str | Path | None) -> Path:
    """The folder of `model`: the default when None, a shipped checkpoint by its name (a bare name, no path
    separator: `./all` is the folder `all`) or one network of it (`all/recipe`, unless that path exists here), else
    the path itself."""
    if model is None:
        return shipped()
    text = str(model)
    if "\\" not in text:
        name, _, member = text.partition("/")
        if name in shipped_names() and (not member or re.match(MEMBER, member) and not Path(text).exists()):
            return shipped(name) / member if member else shipped(name)
    return Path(model)


def fingerprint(folder: Path) -> tuple[tuple[str, int, int], ...]:
    """Each file of a checkpoint folder with its size and modification time: a checkpoint written again at the same
    path is another checkpoint."""
    folder = Path(folder)
    files = sorted(p for p in folder.rglob("*") if p.is_file()) if folder.is_dir() else []
    return tuple((str(p.relative_to(folder)), p.stat().st_size, p.stat().st_mtime_ns) for p in files)


def digest(model: str | Path | None) -> str:
    """What `model` resolves to, as a run's provenance records it: a SHA-256 of the checkpoint's weights, each
    network's config and its routes, not of its card or training figures (a byte-identical retraining is the same
    checkpoint; a retraining under the same name that changed a weight is not)."""
    folder = resolve(model)
    if not (folder / ROUTES).exists() and not ((folder / WEIGHTS).exists() and (folder / CONFIG).exists()):
        raise not_a_checkpoint(folder)
    sha = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.name in (WEIGHTS, CONFIG, ROUTES)):
        data = path.read_bytes()
        if path.name == CONFIG:
            data = json.dumps(json.loads(data).get("model", {}), sort_keys=True).encode()
        sha.update(f"{path.relative_to(folder)}\0{len(data)}\0".encode() + data)
    return sha.hexdigest()


def save(net: WorldModelNet | Ensemble, folder: Path, meta: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(folder / WEIGHTS))
    (folder / CONFIG).write_text(json.dumps({"model": net.config.model_dump(), **meta}, indent=2) + "\n")


def load(folder: Path) -> tuple[WorldModelNet | Ensemble | Routed, dict[str, Any]]:
    """The network and its config.json; of a routed checkpoint, a Routed network and routes.json with each network's
    config.json under "members"."""
    folder = Path(folder)
    if (folder / ROUTES).exists():
        return load_routed(folder)
    if not (folder / WEIGHTS).exists() or not (folder / CONFIG).exists():
        raise not_a_checkpoint(folder)
    meta = json.loads((folder / CONFIG).read_text())
    net = build(ModelConfig.model_validate(meta.get("model", {})))
    net.load_state_dict(load_file(str(folder / WEIGHTS)))
    net.eval()
    return net, meta


def not_a_checkpoint(folder: Path) -> FileNotFoundError:
    return FileNotFoundError(f"{folder}: not a torch world-model checkpoint (needs {CONFIG} and {WEIGHTS}; "
                             f"shipped by name: {', '.join(shipped_names())})")


def load_routed(folder: Path) -> tuple[Routed, dict[str, Any]]:
    try:
        routes = Routes.model_validate_json((folder / ROUTES).read_text())
    except ValidationError as exc:
        raise ValueError(f"{folder / ROUTES}: {first_error(exc)}") from None
    nets, metas = {}, {}
    for name in sorted({*routes.routes.values(), routes.default}):
        if (folder / name / ROUTES).exists():
            raise ValueError(f"{folder / name}: a routed checkpoint's network is a checkpoint of one network, "
                             "not another routed one")
        nets[name], metas[name] = load(folder / name)
    return Routed(nets, routes.routes, routes.default), {**routes.model_dump(), "members": metas}
