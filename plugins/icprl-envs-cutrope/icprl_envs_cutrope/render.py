"""Drawing a Cut-the-Rope world: the raw screenshot, and the annotated one with the numbered ids of what can be used."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from icprl_envs_cutrope.levels import HEIGHT, WIDTH
from icprl_envs_cutrope.physics import (
    BUBBLE_RADIUS,
    CANDY_RADIUS,
    CUSHION_RANGE,
    MOUTH_RADIUS,
    SPIKE_HALF_WIDTH,
    CutRopeWorld,
)

BACKGROUND = (236, 222, 196)
ROPE = (120, 78, 40)
PIN = (90, 90, 100)
ACTIVE_PIN = (60, 120, 200)
CANDY = (220, 40, 60)
CANDY_STRIPE = (250, 210, 60)
OM_NOM = (90, 180, 60)
MOUTH = (120, 20, 30)
BUBBLE = (120, 190, 240)
CUSHION = (70, 110, 170)
SPIKE = (70, 70, 70)
LABEL_TEXT = (0, 0, 0)
LABEL_BOX = (255, 255, 255)
SPIKE_TOOTH = 10.0  # px between spike tips

_FONT = ImageFont.load_default()


def render_world(world: CutRopeWorld) -> np.ndarray:
    """The screenshot of the world now (HEIGHT × WIDTH × 3, uint8)."""
    image = Image.new("RGB", (WIDTH, HEIGHT), BACKGROUND)
    draw = ImageDraw.Draw(image, "RGBA")
    level, state = world.level, world.state
    for spike in level.spikes:
        _draw_spikes(draw, (spike.x1, spike.y1), (spike.x2, spike.y2))
    for i, pin in enumerate(level.active_pins):
        if i in state.active_cut:
            continue
        _dashed_circle(draw, (pin.x, pin.y), pin.radius, ACTIVE_PIN)
    for cushion in level.air_cushions:
        _draw_cushion(draw, cushion.x, cushion.y, math.radians(cushion.angle))
    _draw_om_nom(draw, level.om_nom.x, level.om_nom.y)
    candy = world.candy_position()
    eaten = state.status == "eaten"
    for rope in [*world.pin_ropes.values(), *world.active_ropes.values()]:
        draw.line(rope.points(candy), fill=ROPE, width=3, joint="curve")
    for i, pin in enumerate(level.pins):
        _disc(draw, (pin.x, pin.y), 6, PIN if i not in state.pins_cut else (170, 170, 170))
    for i, pin in enumerate(level.active_pins):
        _disc(draw, (pin.x, pin.y), 7, ACTIVE_PIN if i not in state.active_cut else (170, 170, 170))
    if not eaten:
        _disc(draw, candy, CANDY_RADIUS, CANDY)
        draw.line([(candy[0] - 8, candy[1] - 8), (candy[0] + 8, candy[1] + 8)], fill=CANDY_STRIPE, width=3)
    for i in world.present_bubbles():
        x, y = world.bubble_position(i)
        draw.ellipse(
            [x - BUBBLE_RADIUS, y - BUBBLE_RADIUS, x + BUBBLE_RADIUS, y + BUBBLE_RADIUS],
            fill=(*BUBBLE, 70), outline=(*BUBBLE, 255), width=2,
        )
    return np.asarray(image, dtype=np.uint8).copy()


def annotate_world(world: CutRopeWorld, raw: np.ndarray) -> np.ndarray:
    """The screenshot with "Pin N", "Active Pin N", "Bubble N" and "Air Cushion N" drawn next to what is still there."""
    image = Image.fromarray(raw)
    draw = ImageDraw.Draw(image)
    level, state = world.level, world.state
    labels = [(f"Pin {i + 1}", (p.x, p.y)) for i, p in enumerate(level.pins) if i not in state.pins_cut]
    labels += [
        (f"Active Pin {i + 1}", (p.x, p.y)) for i, p in enumerate(level.active_pins) if i not in state.active_cut
    ]
    labels += [(f"Bubble {i + 1}", world.bubble_position(i)) for i in world.present_bubbles()]
    labels += [(f"Air Cushion {i + 1}", (c.x, c.y)) for i, c in enumerate(level.air_cushions)]
    placed: list[tuple[float, float, float, float]] = []
    for text, (x, y) in labels:
        left, top, right, bottom = draw.textbbox((0, 0), text, font=_FONT)
        w, h = right - left, bottom - top
        tx = min(max(2, x + 9), WIDTH - w - 4)
        ty = min(max(2, y - h - 9), HEIGHT - h - 4)
        for _ in range(8):  # move a label down until it hides no earlier one
            box = (tx - 2, ty - 2, tx + w + 2, ty + h + 2)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed):
                break
            ty = min(ty + h + 6, HEIGHT - h - 4)
        placed.append(box)
        draw.rectangle(box, fill=LABEL_BOX, outline=LABEL_TEXT)
        draw.text((tx - left, ty - top), text, fill=LABEL_TEXT, font=_FONT)
    return np.asarray(image, dtype=np.uint8).copy()


def _disc(draw: ImageDraw.ImageDraw, centre: tuple[float, float], r: float, colour) -> None:
    x, y = centre
    draw.ellipse([x - r, y - r, x + r, y + r], fill=colour)


def _dashed_circle(draw: ImageDraw.ImageDraw, centre: tuple[float, float], r: float, colour) -> None:
    x, y = centre
    for k in range(0, 360, 20):
        draw.arc([x - r, y - r, x + r, y + r], k, k + 10, fill=colour, width=2)


def _draw_om_nom(draw: ImageDraw.ImageDraw, x: float, y: float) -> None:
    r = MOUTH_RADIUS + 10
    draw.ellipse([x - r, y - r + 6, x + r, y + r + 6], fill=OM_NOM)
    draw.ellipse([x - MOUTH_RADIUS * 0.7, y - 6, x + MOUTH_RADIUS * 0.7, y + 10], fill=MOUTH)
    for ex in (x - 12, x + 12):
        _disc(draw, (ex, y - r + 12), 5, (255, 255, 255))
        _disc(draw, (ex, y - r + 12), 2, (0, 0, 0))


def _draw_cushion(draw: ImageDraw.ImageDraw, x: float, y: float, angle: float) -> None:
    c, s = math.cos(angle), math.sin(angle)
    corners = [(-12, -10), (12, -10), (12, 10), (-12, 10)]
    draw.polygon([(x + u * c - v * s, y + u * s + v * c) for u, v in corners], fill=CUSHION)
    tip = (x + c * 40, y + s * 40)
    draw.line([(x + c * 12, y + s * 12), tip], fill=CUSHION, width=3)
    for side in (-1, 1):
        back = angle + math.pi - side * 0.5
        draw.line([tip, (tip[0] + 9 * math.cos(back), tip[1] + 9 * math.sin(back))], fill=CUSHION, width=3)
    reach = (x + c * CUSHION_RANGE, y + s * CUSHION_RANGE)
    draw.line([tip, reach], fill=(*CUSHION, 60), width=1)


def _draw_spikes(draw: ImageDraw.ImageDraw, a: tuple[float, float], b: tuple[float, float]) -> None:
    length = math.dist(a, b)
    teeth = max(1, round(length / SPIKE_TOOTH))
    ux, uy = ((b[0] - a[0]) / length, (b[1] - a[1]) / length) if length else (1.0, 0.0)
    nx, ny = -uy * SPIKE_HALF_WIDTH, ux * SPIKE_HALF_WIDTH
    for k in range(teeth):
        p0 = (a[0] + (b[0] - a[0]) * k / teeth, a[1] + (b[1] - a[1]) * k / teeth)
        p1 = (a[0] + (b[0] - a[0]) * (k + 1) / teeth, a[1] + (b[1] - a[1]) * (k + 1) / teeth)
        mid = ((p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2)
        draw.polygon([(p0[0] - nx, p0[1] - ny), (p1[0] - nx, p1[1] - ny), (mid[0] + nx, mid[1] + ny)], fill=SPIKE)
        draw.polygon([(p0[0] + nx, p0[1] + ny), (p1[0] + nx, p1[1] + ny), (mid[0] - nx, mid[1] - ny)], fill=SPIKE)
