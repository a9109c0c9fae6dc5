"""Drawing PHYRE scenes: PHYRE's flat look (white background, one colour per object) and the annotated grid view.

Images are square, `size` pixels (256 is PHYRE's own resolution; a larger copy for models is drawn at that size, not
upscaled). The annotated view overlays the red 8×8 grid with cells numbered 1–64 row-major from the top left, the
grid DeepPHY's `Cell: N` refers to.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from icprl_envs_phyre.phyre.codec import GRID
from icprl_envs_phyre.phyre.physics import Pose
from icprl_envs_phyre.phyre.scene import SCENE_SIZE, SceneSpec, UserBall

# PHYRE's palette (its renderer's colour table), by the scene schema's colour names.
COLORS = {
    "white": (255, 255, 255),
    "red": (244, 117, 63),
    "green": (2, 179, 80),
    "blue": (8, 114, 183),
    "purple": (183, 81, 183),
    "gray": (180, 180, 180),
    "black": (0, 0, 0),
    "light_red": (246, 188, 163),
}
BALL_COLOR = "red"
GRID_COLOR = (230, 20, 20)


def render_scene(scene: SceneSpec, size: int = SCENE_SIZE, pose: Pose | None = None, ball: UserBall | None = None):
    """The scene as an RGB uint8 array (size, size, 3), at its initial state or at a simulated `pose`.

    A pose covers the scene's bodies and, when one was placed, the user ball last (its creation order).
    """
    scale = size / SCENE_SIZE
    image = Image.new("RGB", (size, size), COLORS["white"])
    draw = ImageDraw.Draw(image)
    for index, body in enumerate(scene.bodies):
        x, y = body.position if pose is None else pose.positions[index]
        angle = body.angle if pose is None else float(pose.angles[index])
        c, s = math.cos(angle), math.sin(angle)
        fill = COLORS[body.color]
        for shape in body.shapes:
            if shape.circle is not None:
                _disc(draw, x, y, shape.circle.radius, scale, size, fill)
            else:
                points = [(x + c * px - s * py, y + s * px + c * py) for px, py in shape.polygon]
                draw.polygon([(u * scale, size - v * scale) for u, v in points], fill=fill)
    if ball is not None:
        bx, by = (ball.x, ball.y) if pose is None or len(pose.positions) <= len(scene.bodies) else pose.positions[-1]
        _disc(draw, bx, by, ball.radius, scale, size, COLORS[BALL_COLOR])
    return np.asarray(image, dtype=np.uint8)


def annotate_grid(raw: np.ndarray) -> np.ndarray:
    """The image with the red 8×8 grid and its cell numbers (1–64, row-major from the top left)."""
    image = Image.fromarray(raw)
    for mask in grid_masks(raw.shape[0]):
        image.paste(GRID_COLOR, (0, 0), mask)
    return np.asarray(image, dtype=np.uint8)


@cache
def grid_masks(size: int) -> tuple[Image.Image, ...]:
    """The grid at one image size as coverage masks, drawn once: 255 on the lines, the glyphs' antialiasing on the
    cell labels. Pasting the grid colour through them in order gives the image that drawing the lines and then the
    64 texts on it gives, pixel for pixel (the same fill-with-mask blend; red over red stays red).

    One mask holds the lines and every label, except where labels overlap (below about 100 px): two blends in turn
    round differently from one, so a label that overlaps an earlier one goes into a later mask.
    """
    lines = Image.new("L", (size, size), 0)
    draw = ImageDraw.Draw(lines)
    cell = size / GRID
    width = max(1, round(size / 256))
    for i in range(1, GRID):
        draw.line([(i * cell, 0), (i * cell, size)], fill=255, width=width)
        draw.line([(0, i * cell), (size, i * cell)], fill=255, width=width)
    masks, placed = [lines], []  # placed: (mask index, inked box) of each label so far
    font = _font(max(8, round(size / 24)))
    for n in range(GRID * GRID):
        row, col = divmod(n, GRID)
        x, y = col * cell + 2 * width, row * cell + width
        left, top = int(x), int(y)  # the label is drawn alone at its fractional offset, then placed whole pixels
        _, _, right, bottom = font.getbbox(str(n + 1))
        label = Image.new("L", (math.ceil(right) + 2, math.ceil(bottom) + 2), 0)
        ImageDraw.Draw(label).text((x - left, y - top), str(n + 1), fill=255, font=font)
        inked = label.getbbox()
        if inked is None:
            continue
        box = (left + inked[0], top + inked[1], left + inked[2], top + inked[3])
        layer = 1 + max((k for k, other in placed if _overlap(box, other)), default=-1)
        if layer == len(masks):
            masks.append(Image.new("L", (size, size), 0))
        masks[layer].paste(255, (left, top), label)
        placed.append((layer, box))
    return tuple(masks)


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _disc(draw: ImageDraw.ImageDraw, x: float, y: float, r: float, scale: float, size: int, fill) -> None:
    u, v = x * scale, size - y * scale
    draw.ellipse([u - r * scale, v - r * scale, u + r * scale, v + r * scale], fill=fill)


@cache
def _font(pixels: int) -> ImageFont.ImageFont:
    return ImageFont.load_default(size=pixels)
