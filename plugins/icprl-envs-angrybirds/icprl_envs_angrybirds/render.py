"""Drawing the slingshot world: the raw side view, and the annotated one with the slingshot, pigs, blocks and TNT
marked and a scale in world units along the ground. Frames are drawn from a pose, so keyframes cost five drawings."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from icprl_envs_angrybirds.physics import Pose, Thing, World

BELOW_GROUND = 1.0  # units of ground shown under the surface
MARGIN_BEHIND, MARGIN_AHEAD, MIN_VIEW = 2.5, 1.5, 12.0  # units
LABEL_LIFT = 0.25  # units above a pig or TNT
SKY = (170, 210, 240)
GROUND = (120, 160, 70)
EARTH = (120, 90, 60)
MATERIAL = {"wood": (200, 150, 80), "ice": (180, 230, 245), "stone": (140, 140, 150)}
PIG = (110, 200, 70)
TNT = (210, 50, 40)
PLATFORM = (95, 85, 80)
BIRD = {"BirdRed": (215, 40, 40), "BirdBlue": (70, 140, 230), "BirdYellow": (245, 210, 40),
        "BirdBlack": (35, 35, 35), "BirdWhite": (245, 245, 240)}
EGG = (250, 250, 235)
SLING = (110, 70, 40)
OUTLINE = (40, 30, 25)
LABEL_BOX = (255, 255, 255)
LABEL_TEXT = (0, 0, 0)

_FONT = ImageFont.load_default()


class View:
    """World units → pixels for a level: from behind the slingshot to past the farthest object (inside the level's
    width, at least MIN_VIEW units), the ground near the bottom edge. Fixed per level, so every frame aligns."""

    def __init__(self, world: World, shape: tuple[int, int]) -> None:
        h, w = shape
        sling_x = world.level.slingshot[0]
        far = max((o.x for o in world.level.objects), default=sling_x + MIN_VIEW)
        self.left = max(-world.half_width, sling_x - MARGIN_BEHIND)
        right = min(world.half_width, max(far + MARGIN_AHEAD, self.left + MIN_VIEW))
        self.scale = w / (right - self.left)
        self.right = right
        self.bottom = world.catalog.ground_top - BELOW_GROUND
        self.height = h

    def __call__(self, x: float, y: float) -> tuple[float, float]:
        return (x - self.left) * self.scale, self.height - (y - self.bottom) * self.scale


def _outline(thing: Thing, pose: tuple[float, float, float], view: View) -> list[tuple[float, float]]:
    x, y, angle = pose
    c, s = math.cos(angle), math.sin(angle)
    return [view(x + c * vx - s * vy, y + s * vx + c * vy) for vx, vy in thing.vertices]


def _fill(thing: Thing) -> tuple[int, int, int]:
    if thing.kind == "block":
        return MATERIAL[thing.material]
    return {"pig": PIG, "tnt": TNT, "platform": PLATFORM, "egg": EGG}.get(thing.kind) or BIRD[thing.type]


def _draw_bird_icon(draw: ImageDraw.ImageDraw, center, radius: float, kind: str) -> None:
    cx, cy = center
    draw.ellipse([cx - radius, cy - radius, cx + radius, cy + radius], fill=BIRD[kind], outline=OUTLINE)


def render_world(world: World, shape: tuple[int, int], pose: Pose | None = None) -> np.ndarray:
    """The side view of the world (shape (h, w) × 3, uint8), now or at a recorded pose."""
    pose = world.pose() if pose is None else pose
    view = View(world, shape)
    h, w = shape
    image = Image.new("RGB", (w, h), SKY)
    draw = ImageDraw.Draw(image)
    _, ground_y = view(0, world.catalog.ground_top)
    draw.rectangle([0, ground_y, w, h], fill=EARTH)
    draw.rectangle([0, ground_y, w, ground_y + 3], fill=GROUND)
    sx, sy = world.level.slingshot
    base, fork = view(sx, world.catalog.ground_top), view(sx, sy + 0.6)
    width = max(2, int(0.12 * view.scale))
    draw.line([base, fork], fill=SLING, width=width)
    for dx in (-0.2, 0.2):
        draw.line([fork, view(sx + dx, sy + 1.0)], fill=SLING, width=width)
    for thing in world.things.values():
        if thing.uid in pose:
            draw.polygon(_outline(thing, pose[thing.uid], view), fill=_fill(thing), outline=OUTLINE)
    radius = 0.23 * view.scale
    queue = list(world.birds_left)
    if queue and not any(t.kind == "bird" and t.uid in pose for t in world.things.values()):
        _draw_bird_icon(draw, view(*world.rest_point), radius, queue.pop(0))
    for i, kind in enumerate(queue):
        _draw_bird_icon(draw, view(sx - 0.8 - 0.6 * i, world.catalog.ground_top + 0.23), radius, kind)
    return np.asarray(image, dtype=np.uint8).copy()


def _label(draw: ImageDraw.ImageDraw, text: str, at: tuple[float, float]) -> None:
    x, y = at
    left, top, right, bottom = draw.textbbox((0, 0), text, font=_FONT)
    tw, th = right - left, bottom - top
    box = [x - tw / 2 - 2, y - th / 2 - 2, x + tw / 2 + 2, y + th / 2 + 2]
    draw.rectangle(box, fill=LABEL_BOX, outline=OUTLINE)
    draw.text((x - tw / 2 - left, y - th / 2 - top), text, fill=LABEL_TEXT, font=_FONT)


def annotate_world(world: World, raw: np.ndarray) -> np.ndarray:
    """The view with "Slingshot", pig ids P1.., block ids B1.., TNT ids T1.. and a ruler in world units."""
    image = Image.fromarray(raw)
    draw = ImageDraw.Draw(image)
    h, w = raw.shape[:2]
    view = View(world, (h, w))
    _, ground_y = view(0, world.catalog.ground_top)
    step = 1 if view.scale >= 24 else 2
    for x in range(math.ceil(view.left), math.floor(view.right) + 1):
        if x % step:
            continue
        px, _ = view(x, 0)
        draw.line([(px, ground_y + 3), (px, ground_y + 8)], fill=LABEL_BOX)
        if x % (2 * step) == 0:
            draw.text((px - 6, ground_y + 9), f"{x}", fill=LABEL_BOX, font=_FONT)
    sx, sy = world.level.slingshot
    _label(draw, "Slingshot", view(sx, sy + 1.6))
    for thing in world.things.values():
        if thing.alive and thing.kind == "block":
            _label(draw, thing.label, view(thing.body.position.x, thing.body.position.y))
    for thing in world.things.values():  # pigs and TNT labelled just above, so that the small ones stay visible
        if thing.alive and thing.kind in ("pig", "tnt"):
            _label(draw, thing.label, view(thing.body.position.x, thing.shape.bb.top + LABEL_LIFT))
    return np.asarray(image, dtype=np.uint8).copy()
