"""The project's 25 task templates, one for each of PHYRE's ball-tier templates 00000-00024 (same goal objects and
the same kind of puzzle; layouts and parameters written here, not copied from PHYRE's data).

A template is a function of a parameter set returning the scene objects (walls excluded), the green object and the
goal object, or None when that combination is not a sound scene. Each template declares its parameter grid; the
builder walks a seeded permutation of the grid's product until it has accepted 100 tasks.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from icprl_envs_phyre.phyre.objects import BAR_THICKNESS, ball, bar, jar, walls
from icprl_envs_phyre.phyre.scene import Body, Goal, SceneSpec, Task

Layout = tuple[list[Body], Body, Body]


@dataclass(frozen=True)
class Template:
    template_id: str
    build: Callable[..., Layout | None]
    grid: dict[str, tuple[Any, ...]]

    def candidates(self, seed: int) -> Iterator[dict[str, Any]]:
        """Every parameter combination once, in a seeded order."""
        names = list(self.grid)
        combos = list(itertools.product(*(self.grid[n] for n in names)))
        for i in np.random.default_rng([seed, int(self.template_id)]).permutation(len(combos)):
            yield dict(zip(names, combos[i]))

    def task(self, params: dict[str, Any], index: int) -> Task | None:
        layout = self.build(**params)
        if layout is None:
            return None
        objects, green, target = layout
        bodies = walls() + objects
        goal = Goal(body_a=4 + _index(objects, green), body_b=4 + _index(objects, target))
        description = f"Make sure the green {green.shape_type} is touching the {target.color} {target.shape_type}."
        return Task(
            task_id=f"{self.template_id}:{index:03d}",
            template=self.template_id,
            description=description,
            goal=goal,
            scene=SceneSpec(bodies=bodies),
        )


def _index(objects: list[Body], body: Body) -> int:
    return next(i for i, o in enumerate(objects) if o is body)


def _span(start: float, stop: float, n: int) -> tuple[float, ...]:
    return tuple(float(v) for v in np.round(np.linspace(start, stop, n), 1))


T = BAR_THICKNESS
FLOOR_Y = T / 2  # a bar lying on the floor
PEG_GAP = 17.0  # px between the centres of neighbouring pegs of an arch: a 25 px ball rests in the notch


def corner_pad(x: float, length: float = 80) -> Body:
    """A purple pad on the floor against the nearer side wall, tilted 3° down toward it: a ball that rolls onto it
    comes to rest in the corner instead of rolling off again."""
    toward_left = x < 128
    angle = 3.0 if toward_left else -3.0
    centre = length / 2 if toward_left else 256 - length / 2
    return bar(centre, FLOOR_Y + length / 2 * np.sin(np.radians(3.0)), length, angle, "purple")


# 00000: two balls on the floor; push one into the other.
def _t00(gx, gd, bx, bd):
    if abs(gx - bx) < (gd + bd) / 2 + 30:
        return None
    green, blue = ball(gx, gd / 2, gd, "green"), ball(bx, bd / 2, bd, "blue")
    return [green, blue], green, blue


# 00001: a small ball on a raised floor; push it over the edge into the pit by the purple wall.
def _t01(side, h, dist, gd):
    wall_x = 3 if side == 0 else 253
    gx = 28 + dist if side == 0 else 228 - dist
    floor = bar(128, h, 200)
    purple = bar(wall_x, 128, 256, 90, "purple")
    green = ball(gx, h + T / 2 + gd / 2, gd, "green")
    return [purple, floor, bar(6, 0, 51, 65), bar(250, 0, 51, -65), green], green, purple


# 00002: a ball drops onto a shelf and stays there; get it to the purple floor.
def _t02(sx, sy, length, offset):
    if not 0 <= sx - length / 2 and sx + length / 2 <= 256:
        return None
    shelf = bar(sx, sy, length)
    green = ball(sx + offset * length / 2, 243, 25, "green")
    purple = bar(128, FLOOR_Y, 256, 0, "purple")
    return [shelf, green, purple], green, purple


# 00003: a green bar stands on a jar; tip it over onto the purple wall.
def _t03(side, jx, length, js):
    wall_x = 3 if side == 0 else 253
    distance = abs(jx - wall_x)
    if not 0.45 * length < distance < 0.95 * length:
        return None
    holder = jar(jx, 0, js)
    green = bar(jx, 0.8 * js + length / 2 - 2, length, 90, "green", dynamic=True)
    purple = bar(wall_x, 128, 256, 90, "purple")
    return [holder, green, purple], green, purple


# 00004: a ball falls beside a see-saw; make it land on the blue bar.
def _t04(h, px, gx, length):
    pivot_y = h + T / 2 + 6.25
    if abs(gx - px) < length / 2 + 20 or not 20 < px - length / 2 and px + length / 2 < 236:
        return None
    floor = bar(128, h, 256)
    pivot = ball(px, pivot_y, 12.5, "black", dynamic=False)
    blue = bar(px, pivot_y + 6.25 + T / 2, length, 0, "blue", dynamic=True)
    green = ball(gx, 243, 25, "green")
    return [floor, pivot, blue, green, bar(gx - 24, 166, 51, 90), bar(gx + 24, 166, 51, 90)], green, blue


# 00005: a ball drops into a jar standing on the purple floor; make the ball touch the floor.
def _t05(jx, size, gy):
    if not size / 3 < jx < 256 - size / 3:
        return None
    purple = bar(128, FLOOR_Y, 256, 0, "purple")
    holder = jar(jx, T, size)
    green = ball(jx, gy, 25, "green")
    return [purple, holder, green], green, purple


# 00006: a ball rests on a shelf; get it to the blue jar standing on the other shelf.
def _t06(h_left, h_right, gx, jx):
    if not 0 <= h_left - h_right <= 40:
        return None
    left, right = bar(55, h_left, 110), bar(176, h_right, 120, -abs(h_left - h_right) / 6)
    green = ball(gx, h_left + T / 2 + 12.5, 25, "green")
    blue = jar(jx, h_right + T / 2, 48, 0, "blue")
    return [blue, left, right, green], green, blue


# 00007: a ball falls through a funnel; get it to the small purple pad at one end of the floor.
def _t07(gx, funnel_y, angle, pad_x):
    green = ball(gx, 250, 13, "green")
    pad = bar(pad_x, FLOOR_Y, 51, 0, "purple")
    rest = bar(256 - pad_x, FLOOR_Y, 205 - 2, 0)
    funnel = [bar(59, funnel_y, 128, -angle), bar(197, funnel_y, 128, angle)]
    cup = [bar(110, T + 6, 12, 90), bar(146, T + 6, 12, 90)]
    return [green, pad, rest, *funnel, *cup], green, pad


# 00008: a ball rolls down a staircase of shelves; land it in the purple jar.
def _t08(top, drop, jx, side, size):
    steps = [bar(24 + 44 * i, top - drop * i, 48, -5 * side) for i in range(4)]
    target = jar(jx, 0, size, 0, "purple", dynamic=False)
    green = ball(12, top + 15, 13, "green")
    if top - drop * 3 < 110:
        return None
    return [*steps, target, green], green, target


# 00009: a green bar stands on a shelf under a ceiling; bring it down to the purple floor.
def _t09(sx, sy, edge, length, ceiling):
    bx = sx + 77 - edge if edge > 0 else sx - 77 - edge
    if sy + length + 12 > ceiling:
        return None
    shelf = bar(sx, sy, 154)
    green = bar(bx, sy + T / 2 + length / 2, length, 90, "green", dynamic=True)
    purple = bar(128, FLOOR_Y, 256, 0, "purple")
    return [shelf, green, purple, bar(128, ceiling, 256)], green, purple


# 00010: a ball rests near the edge of a high shelf; send it over onto the purple bar below.
def _t10(edge, shelf_y, pad_angle, pad_y):
    shelf = bar(60, shelf_y, 120)
    green = ball(120 - edge, shelf_y + T / 2 + 8.5, 17, "green")
    purple = bar(200, pad_y, 110, -pad_angle, "purple")
    return [purple, shelf, green], green, purple


# 00011: a ball falls onto a long ramp that sends it the wrong way; reach the small purple bar.
def _t11(gx, ramp_y, angle, pad_y):
    ramp = bar(90, ramp_y, 150, abs(angle))
    green = ball(gx, 243, 25, "green")
    purple = bar(222, pad_y, 70, -10, "purple")
    if pad_y > ramp_y - 20:
        return None
    return [purple, ramp, green], green, purple


# 00012: a ball drops through a board of pegs; reach the purple pad on the floor.
def _t12(gx, pad_x, rows, shift, pad):
    pegs = []
    for r in range(rows):
        y = 190 - r * 40
        offset = (r % 2) * 16 + shift
        pegs += [ball(x + offset, y, 8, "black", dynamic=False) for x in range(8, 256, 40)]
    green = ball(gx, 235, 25, "green")
    target = corner_pad(pad_x, pad)
    return [green, *pegs, target], green, target


# 00013: the green ball drops into a notch on top of an arch of pegs and stays; knock it off to the purple floor.
def _t13(cx, cy, radius, gx, arc):
    step = 2 * np.arcsin(PEG_GAP / 2 / radius)  # the angle between neighbouring pegs
    span = np.radians(arc)
    n = int(span / step)
    first = np.pi / 2 - n * step / 2
    pegs = [ball(float(cx + radius * np.cos(first + k * step)), float(cy + radius * np.sin(first + k * step)), 13,
                 "black", dynamic=False) for k in range(n + 1)]  # fmt: skip
    if not all(10 < p.position[0] < 246 for p in pegs):
        return None
    green = ball(cx + gx, cy + radius + 6.5 + 12.5 + 2, 25, "green")
    purple = bar(128, FLOOR_Y, 256, 0, "purple")
    return [green, *pegs, purple], green, purple


# 00014: a ball on the floor left of a hanging curtain; get it under and onto the purple floor beyond.
def _t14(gx, gap, post_h, curtain_x):
    curtain_len = 256 - gap
    if not 20 < gx < curtain_x - 30:
        return None
    green = ball(gx, T + 9.5, 19, "green")
    post = bar(gx - 25, T + post_h / 2, post_h, 90)
    curtain = bar(curtain_x, gap + curtain_len / 2, curtain_len, 90)
    purple = bar((256 + curtain_x) / 2, FLOOR_Y, 256 - curtain_x, 0, "purple")
    return [green, post, curtain, bar(curtain_x / 2, FLOOR_Y, curtain_x), purple], green, purple


# 00015: a ball rests in a little cradle of two short bars; knock it down to the purple floor.
def _t15(cx, cy, width):
    purple = bar(128, FLOOR_Y, 256, 0, "purple")
    cradle = [bar(cx - width / 4, cy, width / 2 + 2, -2), bar(cx + width / 4, cy, width / 2 + 2, 2)]
    green = ball(cx, cy + 12.5, 25, "green")
    return [purple, *cradle, green], green, purple


# 00016: a ball rests against a stopper on a tilted shelf; drop it onto the purple pad in a floor pit.
def _t16(sy, angle, pad_x, gd):
    rad = np.radians(angle)
    shelf = bar(60, sy, 120, -angle)
    stopper_x, stopper_y = 60 + 58 * np.cos(rad), sy - 58 * np.sin(rad) + 8
    green = ball(float(stopper_x - gd / 2 - 4), float(stopper_y - 8 + T / 2 + gd / 2 + 3), gd, "green")
    pad = bar((256 + pad_x) / 2, FLOOR_Y, 256 - pad_x, 0, "purple")
    floor = bar(pad_x / 2, FLOOR_Y, pad_x)
    return [floor, pad, shelf, bar(float(stopper_x), float(stopper_y - 5), 6, 90), green], green, pad


# 00017: a ball balances on a standing bar under a ceiling; bring the ball down to the purple floor.
def _t17(x, length, gd, corner):
    purple = bar(128, FLOOR_Y, 256, 0, "purple")
    post = bar(x, T + length / 2, length, 90, "gray", dynamic=True)
    green = ball(x, T + length + gd / 2, gd, "green")
    ceiling = bar(128, T + length + gd + 5 + T / 2, 256)
    if ceiling.position[1] > 250:
        return None
    return [purple, post, green, ceiling, bar(6, 11, corner, -45), bar(250, 11, corner, 45)], green, purple


# 00018: the blue ball sits in a jar on the floor; bring the green ball from its high shelf into the jar.
def _t18(jx, shelf_y, side, distance):
    holder = jar(jx, 0, 72)
    blue = ball(jx, 0.12 * 72 + 8, 16, "blue")
    gx = jx + side * distance
    if not 35 < gx < 221:
        return None
    shelf = bar(gx, shelf_y, 70)
    green = ball(gx, shelf_y + T / 2 + 6.5, 13, "green")
    return [holder, blue, shelf, green], green, blue


# 00019: two balls drop onto the floor; the upper (green) one must end in the purple slot.
def _t19(x, slot_x, width, gap):
    if abs(slot_x - x) < 40:
        return None
    green, gray = ball(x, 243, 25, "green"), ball(x, 243 - 25 - gap, 25)
    floor = bar(128, FLOOR_Y, 256)
    pad = bar(slot_x, T + T / 2, width, 0, "purple")
    sticks = [bar(slot_x - width / 2 - 4, T + 7, 14, 90), bar(slot_x + width / 2 + 4, T + 7, 14, 90)]
    return [green, gray, floor, pad, *sticks], green, pad


# 00020: a ball falls into a channel beside a ladder of bars; the purple floor lies past a gray ball.
def _t20(angle, channel_x, gx, pad_x):
    rungs = [bar(70, 20 + 38.5 * i, 77, -angle) for i in range(6)]
    wall = bar(channel_x, 120, 186, 90)
    green = ball(gx, 241, 21, "green")
    gray = ball(channel_x + 20, T + 12.5, 25)
    purple = bar(pad_x, FLOOR_Y, 256, 0, "purple")
    if not channel_x - 60 < gx < channel_x - 14:
        return None
    return [green, *rungs, wall, gray, purple], green, purple


# 00021: the green ball lies near the edge of a high shelf under a low ceiling; a ramp below the edge leads down to
# the purple jar beside a post. Only a ball that lands on the green ball's outer shoulder tips it over the edge.
def _t21(shelf_y, cell, offset, edge, ceiling, jx):
    gx = 16 + 32 * cell + offset  # just right of a grid column's centre
    shelf_len = gx + edge
    top_y = shelf_y + T + ceiling
    ramp_x0, ramp_y0, ramp_x1, ramp_y1 = shelf_len + 5, shelf_y - 25, jx - 20, 40
    if top_y > 250 or ramp_x1 - ramp_x0 < 40:
        return None
    ramp_len = float(np.hypot(ramp_x1 - ramp_x0, ramp_y0 - ramp_y1))
    ramp_angle = -float(np.degrees(np.arctan2(ramp_y0 - ramp_y1, ramp_x1 - ramp_x0)))
    ramp = bar((ramp_x0 + ramp_x1) / 2, (ramp_y0 + ramp_y1) / 2, ramp_len, ramp_angle)
    shelf = bar(shelf_len / 2, shelf_y, shelf_len)
    ceiling_bar = bar((shelf_len + 10) / 2, top_y, shelf_len + 10)
    post = bar(jx + 26, 40, 80, 90)  # stops a ball that overshoots the jar
    target = jar(jx, 0, 48, 0, "purple", dynamic=False)
    green = ball(gx, shelf_y + T / 2 + 6.5, 13, "green")
    return [shelf, ramp, target, post, ceiling_bar, green], green, target


# 00022: the blue ball lies in a jar at the bottom of a valley; drop the green ball in beside it.
def _t22(jx, shelf_y, shelf_x, gd):
    valley = [bar(14, 55, 128, -56), bar(242, 55, 128, 56)]
    holder = jar(jx, 0, 64)
    blue = ball(jx, 0.12 * 64 + 11.5, 23, "blue")
    shelf = bar(shelf_x, shelf_y, 90)
    green = ball(shelf_x - 10, shelf_y + T / 2 + gd / 2, gd, "green")
    return [*valley, holder, shelf, blue, green], green, blue


# 00023: blue ball in a jar on the right shelf, green ball on the left shelf, a gap between.
def _t23(left_y, right_y, gx, tilt):
    left = bar(60, left_y, 100)
    green = ball(gx, left_y + T / 2 + 9.75, 19.5, "green")
    if left_y - right_y < 75:
        return None
    right = bar(150, right_y, 90, tilt)
    holder = jar(150, right_y + T / 2 + 1, 80)
    blue = ball(150, right_y + T + 1 + 0.12 * 80 + 10.5, 21, "blue")
    return [left, green, right, holder, blue], green, blue


# 00024: a gray ball plugs the gap between two short shelves sloping away from it; the green ball drops onto the
# plug and balances there; it must reach the purple floor.
def _t24(gap_x, shelf_y, plug, gap, shelf):
    if gap >= plug - 4:
        return None
    offset = gap / 2 + shelf / 2
    shelves = [bar(gap_x - offset, shelf_y, shelf, 8), bar(gap_x + offset, shelf_y, shelf, -8)]
    inner_y = shelf_y + shelf / 2 * np.sin(np.radians(8)) + 1.0  # the shelves' raised inner ends, and a margin
    plug_y = inner_y + T / 2 + np.sqrt((plug / 2) ** 2 - (gap / 2) ** 2)
    gray = ball(gap_x, float(plug_y), plug)
    green = ball(gap_x, 217, 25, "green")
    purple = bar(128, FLOOR_Y, 256, 0, "purple")
    return [green, gray, *shelves, purple], green, purple


TEMPLATES = {
    t.template_id: t
    for t in [
        Template("00000", _t00, {"gx": _span(15, 240, 12), "gd": (14, 18, 22, 26, 30), "bx": _span(15, 240, 12),
                                 "bd": (16, 22, 28, 34)}),
        Template("00001", _t01, {"side": (0, 1), "h": (20, 30, 40, 50), "dist": _span(12, 80, 12),
                                 "gd": (16, 20, 24)}),
        Template("00002", _t02, {"sx": _span(40, 216, 12), "sy": _span(60, 150, 6), "length": (64, 96, 128),
                                 "offset": (-0.6, -0.3, 0.0, 0.3, 0.6)}),
        Template("00003", _t03, {"side": (0, 1), "jx": _span(60, 196, 18), "length": (77, 90, 103, 116, 128),
                                 "js": (28, 32, 36)}),
        Template("00004", _t04, {"h": (28, 40, 52), "px": _span(60, 196, 8), "gx": _span(30, 226, 10),
                                 "length": (90, 104, 118)}),
        Template("00005", _t05, {"jx": _span(50, 206, 14), "size": (96, 104, 112, 120, 128), "gy": (200, 217, 235)}),
        Template("00006", _t06, {"h_left": _span(70, 130, 5), "h_right": _span(70, 130, 5),
                                 "gx": _span(60, 96, 5), "jx": _span(170, 220, 5)}),
        Template("00007", _t07, {"gx": _span(120, 160, 9), "funnel_y": _span(180, 215, 6), "angle": (20, 24, 28),
                                 "pad_x": (26, 230)}),
        Template("00008", _t08, {"top": _span(190, 215, 6), "drop": _span(18, 30, 5), "jx": _span(160, 224, 17),
                                 "side": (1,), "size": (80, 96, 112)}),
        Template("00009", _t09, {"sx": _span(80, 176, 7), "sy": _span(70, 140, 6), "edge": (-24, -16, -8, 8, 16, 24),
                                 "length": (51, 64, 77), "ceiling": (206, 222, 238)}),
        Template("00010", _t10, {"edge": (10, 16, 22, 28), "shelf_y": _span(120, 180, 7), "pad_angle": (4, 8, 12),
                                 "pad_y": _span(40, 90, 6)}),
        Template("00011", _t11, {"gx": _span(120, 170, 8), "ramp_y": _span(120, 180, 7), "angle": (-19, -15, 15, 19),
                                 "pad_y": _span(60, 110, 6)}),
        Template("00012", _t12, {"gx": _span(20, 236, 19), "pad_x": (40, 216), "rows": (3, 4, 5),
                                 "shift": (0, 8), "pad": (60, 80)}),
        Template("00013", _t13, {"cx": _span(60, 196, 6), "cy": (50, 70, 90, 110), "radius": (50, 60, 70, 80),
                                 "gx": (-8, -4, 4, 8), "arc": (60, 80, 100)}),
        Template("00014", _t14, {"gx": _span(25, 90, 6), "gap": _span(30, 60, 5), "post_h": (30, 36, 42, 48),
                                 "curtain_x": _span(120, 150, 4)}),
        Template("00015", _t15, {"cx": _span(40, 216, 12), "cy": _span(80, 180, 9), "width": (24, 32, 40)}),
        Template("00016", _t16, {"sy": _span(80, 160, 6), "angle": (4, 8, 12), "pad_x": _span(100, 140, 9),
                                 "gd": (11, 13, 15)}),
        Template("00017", _t17, {"x": _span(40, 216, 12), "length": _span(80, 130, 6), "gd": (39, 45, 52, 58, 65),
                                 "corner": (14, 28, 42)}),
        Template("00018", _t18, {"jx": _span(40, 216, 8), "shelf_y": _span(80, 160, 9), "side": (-1, 1),
                                 "distance": (40, 45, 50, 55, 60, 65, 70)}),
        Template("00019", _t19, {"x": _span(30, 226, 10), "slot_x": _span(30, 226, 10), "width": (26, 38, 51),
                                 "gap": (20, 40, 60)}),
        Template("00020", _t20, {"angle": (24, 28, 32, 36, 40, 45), "channel_x": _span(130, 160, 4),
                                 "gx": _span(80, 140, 13), "pad_x": (270, 285, 300)}),
        Template("00021", _t21, {"shelf_y": _span(120, 200, 5), "cell": (0, 1, 2, 3), "offset": (4, 6, 8, 10, 12),
                                 "edge": (8, 12, 16), "ceiling": (36, 48, 64), "jx": _span(170, 220, 4)}),
        Template("00022", _t22, {"jx": _span(110, 146, 5), "shelf_y": _span(80, 150, 6), "shelf_x": _span(60, 196, 7),
                                 "gd": (11, 14, 17)}),
        Template("00023", _t23, {"left_y": _span(120, 180, 6), "right_y": _span(5, 50, 6), "gx": _span(30, 90, 5),
                                 "tilt": (2, 5, 7)}),
        Template("00024", _t24, {"gap_x": _span(70, 186, 8), "shelf_y": _span(60, 160, 6), "plug": (25, 29, 33),
                                 "gap": (16, 20, 24), "shelf": (30, 40, 50)}),
    ]
}  # fmt: skip
