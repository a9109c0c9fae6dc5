"""PHYRE's object kinds as scene bodies: ball, bar, jar, standing sticks, and the four walls around the canvas.

Proportions are PHYRE's, as its task data shows them (`shared/reference/phyre/`): a bar is `length` × 5.12 px
(256 / 50); a jar of size D is 0.8·D tall, 2D/3 wide at the rim and 0.53·D at the base, with walls and base
0.12·D thick, its origin at the centre of the base plate; standing sticks are two upright sticks on a base bar.
Sizes are PHYRE's "diameter" scalar. Angles are in degrees here (counter-clockwise), radians in the scene.
"""

from __future__ import annotations

import math

from icprl_envs_phyre.phyre.scene import SCENE_SIZE, Body, Shape

BAR_THICKNESS = SCENE_SIZE / 50
WALL_THICKNESS = 5.0


def ball(x: float, y: float, diameter: float, color: str = "gray", dynamic: bool = True) -> Body:
    return Body(
        dynamic=dynamic,
        position=(x, y),
        color=color,
        shape_type="ball",
        diameter=diameter,
        shapes=[Shape(circle={"radius": diameter / 2})],
    )


def bar(
    x: float, y: float, length: float, angle: float = 0.0, color: str = "black", dynamic: bool = False
) -> Body:
    half_l, half_t = length / 2, BAR_THICKNESS / 2
    return Body(
        dynamic=dynamic,
        position=(x, y),
        angle=math.radians(angle),
        color=color,
        shape_type="bar",
        diameter=math.hypot(length, BAR_THICKNESS),
        shapes=[Shape(polygon=[(half_l, half_t), (-half_l, half_t), (-half_l, -half_t), (half_l, -half_t)])],
    )


def jar(x: float, y: float, size: float, angle: float = 0.0, color: str = "gray", dynamic: bool = True) -> Body:
    """A jar standing on (x, y) when upright: y is the bottom of its base plate."""
    thick = 0.12 * size
    base, rim, height = 0.2667 * size, size / 3, 0.8 * size
    top, bottom = height - thick / 2, -thick / 2
    plate = [(base, thick / 2), (-base, thick / 2), (-base, bottom), (base, bottom)]
    left = [(-rim, top), (-base, bottom), (-base + thick, bottom), (-rim + thick, top)]
    right = [(rim, top), (rim - thick, top), (base - thick, bottom), (base, bottom)]
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    return Body(
        dynamic=dynamic,
        position=(x - s * thick / 2, y + c * thick / 2),
        angle=math.radians(angle),
        color=color,
        shape_type="jar",
        diameter=size,
        shapes=[Shape(polygon=p) for p in (plate, left, right)],
    )


def walls() -> list[Body]:
    """PHYRE's four static walls just outside the canvas (bottom, left, top, right), bodies 0-3 of every scene."""
    half, t = SCENE_SIZE / 2, WALL_THICKNESS / 2
    horizontal = [(half, t), (-half, t), (-half, -t), (half, -t)]
    vertical = [(t, half), (-t, half), (-t, -half), (t, -half)]
    placements = [((half, -t), horizontal), ((-t, half), vertical), ((half, SCENE_SIZE + t), horizontal),
                  ((SCENE_SIZE + t, half), vertical)]  # fmt: skip
    return [
        Body(dynamic=False, position=p, color="black", shape_type="undefined", diameter=math.hypot(SCENE_SIZE, 5),
             shapes=[Shape(polygon=poly)])  # fmt: skip
        for p, poly in placements
    ]
