"""Drawing I-PHYRE scenes in the original's colours: gray eliminable blocks, black fixed ones, blue moving ones, red
balls; the annotated image adds each gray block's index id, the number an action names."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from icprl_envs_phyre.iphyre.game import GameParams
from icprl_envs_phyre.iphyre.physics import SCREEN, SEGMENT_RADIUS, Pose

SIZE = int(SCREEN)
BACKGROUND = (255, 255, 255)
GRAY, BLACK, BLUE, RED = (150, 150, 150), (30, 30, 30), (60, 110, 220), (220, 40, 40)
JOINT, SPRING = (90, 60, 30), (40, 160, 80)
LABEL_BOX, LABEL_TEXT = (255, 230, 0), (0, 0, 0)
FONT = ImageFont.load_default(size=18)


def _block_ends(params: GameParams, pose: Pose, i: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """A block's end points in the world at this pose (its local end points turned by the body's angle)."""
    cx0, cy0 = params.centre(i)
    (x, y), angle = pose.positions[i], pose.angles[i]
    cos, sin = math.cos(angle), math.sin(angle)
    ends = []
    for ex, ey in params.block[i]:
        lx, ly = ex - cx0, ey - cy0
        ends.append((x + lx * cos - ly * sin, y + lx * sin + ly * cos))
    return ends[0], ends[1]


def _spring_path(a: tuple[float, float], b: tuple[float, float], coils: int = 8) -> list[tuple[float, float]]:
    (ax, ay), (bx, by) = a, b
    length = math.hypot(bx - ax, by - ay) or 1.0
    nx, ny = -(by - ay) / length * 6, (bx - ax) / length * 6
    points = [a]
    for k in range(1, 2 * coils):
        t, side = k / (2 * coils), (1 if k % 2 else -1)
        points.append((ax + (bx - ax) * t + nx * side, ay + (by - ay) * t + ny * side))
    return points + [b]


def render_scene(params: GameParams, pose: Pose) -> np.ndarray:
    """The scene as the player sees it, 600x600 RGB."""
    image = Image.new("RGB", (SIZE, SIZE), BACKGROUND)
    draw = ImageDraw.Draw(image)
    r = SEGMENT_RADIUS
    for i in range(len(params.block)):
        if not pose.present[i]:
            continue
        colour = BLUE if params.dynamic[i] else GRAY if params.eli[i] else BLACK
        a, b = _block_ends(params, pose, i)
        draw.line([a, b], fill=colour, width=int(2 * r))
        for x, y in (a, b):
            draw.ellipse([x - r, y - r, x + r, y + r], fill=colour)
    nb = len(params.block)
    for k, (_, _, radius) in enumerate(params.ball):
        if pose.present[nb + k]:
            x, y = pose.positions[nb + k]
            draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=RED)
    for pairs, colour in ((params.joint, JOINT), (params.spring, SPRING)):
        for i, j in pairs:
            if pose.present[i] and pose.present[j]:
                a, b = pose.positions[i], pose.positions[j]
                path = [a, b] if colour == JOINT else _spring_path(a, b)
                draw.line(path, fill=colour, width=3)
    return np.asarray(image, dtype=np.uint8)


def render_annotated(params: GameParams, pose: Pose, scene: np.ndarray, caption: str = "") -> np.ndarray:
    """The scene with each present gray block's index id on it (and an optional caption, e.g. the time)."""
    image = Image.fromarray(scene)
    draw = ImageDraw.Draw(image)
    for index, block in enumerate(params.eliminable_blocks):
        if not pose.present[block]:
            continue
        x, y = params.centre(block)
        label = str(index)
        left, top, right, bottom = draw.textbbox((0, 0), label, font=FONT)
        w, h = right - left, bottom - top
        draw.rectangle([x - w / 2 - 4, y - h / 2 - 4, x + w / 2 + 4, y + h / 2 + 4], fill=LABEL_BOX, outline=LABEL_TEXT)
        draw.text((x - w / 2 - left, y - h / 2 - top), label, fill=LABEL_TEXT, font=FONT)
    if caption:
        left, top, right, bottom = draw.textbbox((SIZE - 8, 8), caption, font=FONT, anchor="ra")
        draw.rectangle([left - 4, top - 4, right + 4, bottom + 4], fill=BACKGROUND)
        draw.text((SIZE - 8, 8), caption, fill=LABEL_TEXT, font=FONT, anchor="ra")
    return np.asarray(image, dtype=np.uint8)
