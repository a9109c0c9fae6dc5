"""Fidelity of the angrybirds simulator against Science Birds' reference data (shared/reference/angrybirds).

Prints, each with its reference: block/pig/bird masses vs objects.json; a red bird's free flight vs the launch law
integrated as Box2D does (semi-implicit Euler, g·0.48, Δt 0.02) and vs the continuous parabola; the explosion law's
Δv = P/(2 d m) and damage D/d on a pig; the shipped level files' declared object counts. Run:
    python benchmarks/angrybirds_fidelity.py [--reference shared/reference/angrybirds]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from icprl_core.testing import reference_path

from icprl_envs_angrybirds.levels import Level, LevelObject, load_science_birds_file
from icprl_envs_angrybirds.objects import catalog
from icprl_envs_angrybirds.physics import World


def masses(reference: Path) -> None:
    data = json.loads((reference / "objects.json").read_text())
    worst = 0.0
    for name, entry in data["blocks"].items():
        derived = entry["derived_mass"]
        ref = derived.get("mass", derived.get("mass_if_outer_path_only"))
        worst = max(worst, abs(catalog().blocks[name].mass - ref))
    print(f"block masses: max |ours - objects.json derived_mass| = {worst:.2e} over {len(data['blocks'])} blocks")


def flight() -> None:
    level = Level(id="empty", birds=("BirdRed",), objects=())
    world = World(level)
    angle, power = 40.0, 0.9
    (x0, y0), (vx, vy) = world.launch_velocity("BirdRed", angle, power)
    world = World(level)
    world.birds_left.pop(0)
    bird = world._spawn_bird("BirdRed", (x0, y0), (vx, vy))
    g = catalog().gravity * catalog().birds["BirdRed"].launch_gravity_scale
    dt = catalog().dt
    x, y, v = x0, y0, vy
    euler_err = parabola_err = 0.0
    for n in range(1, 60):
        world.step()
        v -= g * dt
        x += vx * dt
        y += v * dt
        t = n * dt
        px, py = x0 + vx * t, y0 + vy * t - 0.5 * g * t * t
        bx, by = bird.body.position
        euler_err = max(euler_err, math.hypot(bx - x, by - y))
        parabola_err = max(parabola_err, math.hypot(bx - px, by - py))
    law_vx = 10 * power * math.cos(math.radians(angle))
    print(f"horizontal speed in flight at power {power}, {angle:g} deg: {bird.body.velocity.x:.6f} units/s "
          f"(launch law 10 x power x cos = {law_vx:.6f})")
    print(f"red bird flight, 1.2 s: max deviation from semi-implicit Euler law {euler_err:.2e} units, "
          f"from the continuous parabola {parabola_err:.4f} units (the integrator's O(dt) drift)")


def explosion() -> None:
    d = 1.2
    level = Level(id="boom", birds=("BirdRed",), objects=(
        LevelObject(kind="TNT", x=0.0, y=-3.17), LevelObject(kind="Pig", type="BasicBig", x=d, y=-3.17 + 0.02)))
    world = World(level)
    tnt, pig = world.things[0], world.things[1]
    d = abs(pig.body.position - tnt.body.position)
    world._explode(tnt, catalog().tnt_explosion)
    law = catalog().tnt_explosion
    print(f"explosion at d={d:.3f}: pig dv = {abs(pig.body.velocity):.4f} (law P/(2 d m) = "
          f"{law.power / (2 * d * catalog().pigs['BasicBig'].mass):.4f}); damage = {6 - pig.life:.4f} "
          f"(law D/d = {law.damage / d:.4f})")


def levels(reference: Path) -> None:
    for path in sorted((reference / "levels").glob("*.xml")):
        level = load_science_birds_file(path)
        world = World(level)
        counts = {k: level.count(k) for k in ("Block", "Pig", "TNT", "Platform")}
        built = {k: len(world.alive(v)) for k, v in
                 (("Block", "block"), ("Pig", "pig"), ("TNT", "tnt"), ("Platform", "platform"))}
        print(f"{path.name}: birds {len(level.birds)}, declared {counts}, built {built}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--reference", type=Path, default=reference_path("angrybirds", anchor=__file__),
                        help="Science Birds' reference folder (objects.json, levels/)")
    args = parser.parse_args()
    if args.reference is None:
        parser.error("no shared/reference/angrybirds found beside the repository: give --reference")
    masses(args.reference)
    flight()
    explosion()
    levels(args.reference)


if __name__ == "__main__":
    main()
