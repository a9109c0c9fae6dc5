"""Science Birds' object data (shapes, masses, drag, life, launch and ability laws), read from the game's own numbers.

`data/science_birds_objects.json` is the reference `objects.json` copied unchanged (Science Birds, commit 2b253dd,
GPL-3.0-or-later, L. N. Ferreira; see the reference README for provenance); this module turns it into the few typed
specs the simulator needs, so that every constant the physics uses is traceable to a file of the game.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

MATERIALS = ("wood", "stone", "ice")
BIRD_KINDS = ("BirdRed", "BirdBlue", "BirdYellow", "BirdBlack", "BirdWhite")
PIG_KINDS = ("BasicSmall", "BasicMedium", "BasicBig")
DEFAULT_FRICTION = 0.4  # Unity's built-in PhysicsMaterial2D (not in the repository; the README's gaps say so)


@dataclass(frozen=True)
class BodySpec:
    """One prefab's rigid body: its collider outline (polygon paths or a box), mass and motion settings."""

    name: str
    vertices: tuple[tuple[float, float], ...]
    mass: float
    gravity_scale: float
    linear_drag: float
    angular_drag: float
    life: float
    size: tuple[float, float]  # sprite size, for drawing


@dataclass(frozen=True)
class BirdSpec:
    body: BodySpec
    scale: float
    launch_force: float
    launch_gravity_scale: float
    drag_radius: float
    multipliers: dict[str, float]
    ability: dict


@dataclass(frozen=True)
class Explosion:
    """The one explosion law of ABTNT.cs: radius A, impulse P/(2d), damage D/d."""

    radius: float
    power: float
    damage: float


@dataclass(frozen=True)
class Catalog:
    blocks: dict[str, BodySpec]
    pigs: dict[str, BodySpec]
    birds: dict[str, BirdSpec]
    tnt: BodySpec
    egg: BodySpec
    tnt_explosion: Explosion
    egg_explosion: Explosion
    platform_size: float
    slingshot_post: tuple[tuple[float, float], ...]
    friction: dict[str, float]
    life_multiplier: dict[str, float]
    gravity: float
    dt: float
    ground_top: float
    level_size: tuple[float, float]
    sling_select: tuple[float, float]


def _outline(collider: dict) -> tuple[tuple[float, float], ...]:
    """The outer outline of a collider: its first polygon path, or the four corners of its box."""
    if collider["type"] == "BoxCollider2D":
        w, h = collider["size"]["x"] / 2, collider["size"]["y"] / 2
        ox, oy = collider["offset"]["x"], collider["offset"]["y"]
        return ((ox - w, oy - h), (ox + w, oy - h), (ox + w, oy + h), (ox - w, oy + h))
    return tuple((p["x"], p["y"]) for p in collider["paths"][0])


def _area(vertices: tuple[tuple[float, float], ...]) -> float:
    return abs(sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1]))) / 2


def _script_field(entry: dict, name: str) -> float:
    for script in entry.get("scripts", []):
        if name in script["serialized_fields"]:
            return float(script["serialized_fields"][name])
    raise KeyError(f"{entry['name']}: no {name}")


def _body(entry: dict) -> BodySpec:
    rb = entry["rigidbody2d"]
    vertices = _outline(entry["colliders"][0])
    mass = _area(vertices) if rb["use_auto_mass"] else float(rb["mass"])  # auto mass: area x density 1
    size = entry["sprite_renderer"]["size_world_units"]
    return BodySpec(
        name=entry["name"],
        vertices=vertices,
        mass=mass,
        gravity_scale=float(rb["gravity_scale"]),
        linear_drag=float(rb["linear_drag"]),
        angular_drag=float(rb["angular_drag"]),
        life=_script_field(entry, "_life"),
        size=(size["x"], size["y"]),
    )


def _explosion(entry: dict) -> Explosion:
    return Explosion(
        radius=_script_field(entry, "_explosionArea"),
        power=_script_field(entry, "_explosionPower"),
        damage=_script_field(entry, "_explosionDamage"),
    )


def _bird(entry: dict) -> BirdSpec:
    scale = float(entry.get("transform", {}).get("local_scale", {}).get("x", 1.0))
    launch = entry["launch"]
    multipliers = {m: float(entry["damage_multipliers_vs_blocks"][m]) for m in MATERIALS}
    return BirdSpec(
        body=_body(entry),
        scale=scale,
        launch_force=float(launch["launch_force"]),
        launch_gravity_scale=float(launch["launch_gravity_scale"]),
        drag_radius=float(launch["drag_radius"]),
        multipliers=multipliers,
        ability=dict(entry["ability"]),
    )


@lru_cache(maxsize=1)
def catalog() -> Catalog:
    """The Science Birds object data the simulator uses (read once)."""
    text = resources.files("icprl_envs_angrybirds").joinpath("data/science_birds_objects.json").read_text()
    data = json.loads(text)
    world = data["world"]
    constants = world["level_constants"]
    return Catalog(
        blocks={name: _body(entry) for name, entry in data["blocks"].items()},
        pigs={name: _body(data["pigs"][name]) for name in PIG_KINDS},
        birds={name: _bird(data["birds"][name]) for name in BIRD_KINDS},
        tnt=_body(data["tnt"]),
        egg=_body(data["egg"]),
        tnt_explosion=_explosion(data["tnt"]),
        egg_explosion=_explosion(data["egg"]),
        platform_size=float(data["platform"]["colliders"][0]["size"]["x"]),
        slingshot_post=_outline(data["slingshot"]["children"][1]["colliders"][0]),
        friction={m: float(data["materials"][m]["friction"]) for m in MATERIALS},
        life_multiplier={m: float(data["materials"][m]["life_multiplier"]) for m in MATERIALS},
        gravity=-float(world["physics2d"]["gravity"]["y"]),
        dt=float(world["time"]["fixed_timestep"]),
        ground_top=float(world["ground"]["derived_ground_top_y"]),
        level_size=(float(constants["LEVEL_ORIGINAL_SIZE"]["x"]), float(constants["LEVEL_ORIGINAL_SIZE"]["y"])),
        sling_select=(float(constants["SLING_SELECT_POS"]["x"]), float(constants["SLING_SELECT_POS"]["y"])),
    )
