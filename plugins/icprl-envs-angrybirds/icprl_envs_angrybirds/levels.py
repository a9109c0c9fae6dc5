"""Levels: the validated level model and the Science Birds XML reader (the task sets are in `tasks`).

A level is untrusted input (a file someone hands us), so it is parsed without an XML parser's entity machinery, size-
limited, and validated by pydantic before anything is built from it.

Science Birds' own level files are not well-formed XML (a wrong `encoding="utf-16"` declaration, `<Camera>` and
`<Slingshot>` never closed). The game reads them with a forward-only reader that never reaches the mismatched end tags;
`parse_science_birds_xml` does the same by tokenising start tags with a regular expression, so it reads those files as
they ship and clean XML alike. It follows the game's loader: `width` defaults to 1, Camera's four numbers and the
Slingshot's x/y are required, a Block needs one of the case-sensitive materials, a Pig's material is ignored, TNT and
Platform ignore `type`, a Platform takes `scaleX`/`scaleY`, and any other element is an error. (The game's
node-pairing loop would skip every second `<Bird>` if two had no whitespace between them; we read every element.)
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from icprl_core.validation import first_error

from icprl_envs_angrybirds.objects import BIRD_KINDS, MATERIALS, PIG_KINDS, catalog

MAX_LEVEL_BYTES = 1_000_000
MAX_OBJECTS = 400
COORD_LIMIT = 200.0

_TAG = re.compile(r"<\s*(/?)\s*([A-Za-z_][\w.-]*)((?:\s+[\w.:-]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*)\s*(/?)\s*>")
_ATTR = re.compile(r"([\w.:-]+)\s*=\s*(?:\"([^\"]*)\"|'([^']*)')")


class LevelError(ValueError):
    """A level file or level data that cannot be played; the message says what was wrong."""


class LevelObject(BaseModel):
    """One object of a level, in Science Birds' terms (world units, centre position, rotation in degrees CCW)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Literal["Block", "Pig", "TNT", "Platform"]
    type: str = ""
    material: Literal["wood", "stone", "ice"] | None = None
    x: float = Field(ge=-COORD_LIMIT, le=COORD_LIMIT)
    y: float = Field(ge=-COORD_LIMIT, le=COORD_LIMIT)
    rotation: float = Field(default=0.0, ge=-3600, le=3600)
    scale_x: float = Field(default=1.0, gt=0, le=100)
    scale_y: float = Field(default=1.0, gt=0, le=100)

    @model_validator(mode="after")
    def _known_type(self) -> "LevelObject":
        if self.kind == "Block":
            if self.type not in catalog().blocks:
                raise ValueError(f"unknown block type {self.type!r} (known: {', '.join(catalog().blocks)})")
            if self.material is None:
                raise ValueError(f"block {self.type} needs a material ({', '.join(MATERIALS)})")
        if self.kind == "Pig" and self.type not in PIG_KINDS:
            raise ValueError(f"unknown pig type {self.type!r} (known: {', '.join(PIG_KINDS)})")
        return self


class Level(BaseModel):
    """A playable level: its birds in launch order, the slingshot and the objects."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    id: str = Field(min_length=1, max_length=80)
    width: int = Field(default=1, ge=1, le=10)
    birds: tuple[str, ...] = Field(min_length=1, max_length=20)
    slingshot: tuple[float, float] = (-5.0, -2.5)
    objects: tuple[LevelObject, ...] = Field(max_length=MAX_OBJECTS)

    @field_validator("birds")
    @classmethod
    def _known_birds(cls, birds: tuple[str, ...]) -> tuple[str, ...]:
        for bird in birds:
            if bird not in BIRD_KINDS:
                raise ValueError(f"unknown bird {bird!r} (known: {', '.join(BIRD_KINDS)})")
        return birds

    @field_validator("slingshot")
    @classmethod
    def _finite_slingshot(cls, xy: tuple[float, float]) -> tuple[float, float]:
        if not all(math.isfinite(v) and abs(v) <= COORD_LIMIT for v in xy):
            raise ValueError("slingshot position out of range")
        return xy

    def count(self, kind: str) -> int:
        return sum(1 for o in self.objects if o.kind == kind)


def _number(attrs: dict[str, str], key: str, where: str, default: float | None = None) -> float:
    """An invariant-culture float, as the game's Convert.ToDouble reads the files ('.' decimal separator)."""
    if key not in attrs:
        if default is None:
            raise LevelError(f"{where}: missing required attribute {key!r}")
        return default
    try:
        value = float(attrs[key])
    except ValueError:
        raise LevelError(f"{where}: {key}={attrs[key]!r} is not a number") from None
    if not math.isfinite(value):
        raise LevelError(f"{where}: {key} must be finite")
    return value


def parse_science_birds_xml(text: str, level_id: str) -> Level:
    """A Science Birds level file (as the game ships them, or clean XML) as a validated Level."""
    if len(text) > MAX_LEVEL_BYTES:
        raise LevelError(f"level file too large ({len(text)} characters, limit {MAX_LEVEL_BYTES})")
    tags = [(m.group(1) == "/", m.group(2), {k: a or b for k, a, b in _ATTR.findall(m.group(3))})
            for m in _TAG.finditer(text)]
    width, slingshot, camera_seen = 1, None, False
    birds: list[str] = []
    objects: list[LevelObject] = []
    section = None
    for closing, name, attrs in tags:
        if closing:
            if name in ("Birds", "GameObjects"):
                section = None
            if name == "GameObjects":
                break  # the loader never reads past </GameObjects>
            continue
        if name == "Level":
            width = int(_number(attrs, "width", "Level", default=1))
        elif name == "Camera":
            for key in ("x", "y", "minWidth", "maxWidth"):
                _number(attrs, key, "Camera")
            camera_seen = True
        elif name in ("Birds", "GameObjects"):
            section = name
        elif name == "Slingshot":
            slingshot = (_number(attrs, "x", "Slingshot"), _number(attrs, "y", "Slingshot"))
        elif section == "Birds":
            birds.append(attrs.get("type", ""))
        elif section == "GameObjects":
            where = f"{name} #{len(objects) + 1}"
            if name not in ("Block", "Pig", "TNT", "Platform"):
                raise LevelError(f"{where}: unknown element <{name}> (the game's loader fails on it)")
            obj = {"kind": name, "x": _number(attrs, "x", where), "y": _number(attrs, "y", where),
                   "rotation": _number(attrs, "rotation", where, default=0.0)}
            if name == "Block":
                obj["type"] = attrs.get("type", "")
                obj["material"] = attrs.get("material") or None
            elif name == "Pig":
                obj["type"] = attrs.get("type", "")
            elif name == "Platform":
                obj["scale_x"] = _number(attrs, "scaleX", where, default=1.0)
                obj["scale_y"] = _number(attrs, "scaleY", where, default=1.0)
            try:
                objects.append(LevelObject(**obj))
            except ValidationError as exc:
                raise LevelError(f"{where}: {first_error(exc)}") from None
    if not camera_seen:
        raise LevelError("no <Camera> element (the game's loader requires one)")
    if slingshot is None:
        raise LevelError("no <Slingshot> element")
    try:
        return Level(id=level_id, width=width, birds=tuple(birds), slingshot=slingshot, objects=tuple(objects))
    except ValidationError as exc:
        raise LevelError(f"{level_id}: {first_error(exc)}") from None


def load_science_birds_file(path: str | Path) -> Level:
    """The level in a Science Birds file, its id the file's stem; a LevelError names the file."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_LEVEL_BYTES:
            raise LevelError(f"more than {MAX_LEVEL_BYTES} bytes")
        return parse_science_birds_xml(path.read_text(encoding="utf-8", errors="replace"), path.stem)
    except FileNotFoundError:
        raise LevelError(f"level file {path} does not exist") from None
    except OSError as exc:
        raise LevelError(f"level file {path}: cannot be read ({exc.strerror or exc})") from None
    except LevelError as exc:
        raise LevelError(f"level file {path}: {exc}") from None
