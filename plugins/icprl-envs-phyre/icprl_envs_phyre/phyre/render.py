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
    size = raw.shape[0]
    image = Image.fromarray(raw)
    draw = ImageDraw.Draw(image)
    cell = size / GRID
    width = max(1, round(size / 256))
    for i in range(1, GRID):
        draw.line([(i * cell, 0), (i * cell, size)], fill=GRID_COLOR, width=width)
        draw.line([(0, i * cell), (size, i * cell)], fill=GRID_COLOR, width=width)
    font = _font(max(8, round(size / 24)))
    for n in range(GRID * GRID):
        row, col = divmod(n, GRID)
        draw.text((col * cell + 2 * width, row * cell + width), str(n + 1), fill=GRID_COLOR, font=font)
    return np.asarray(image, dtype=np.uint8)


def _disc(draw: ImageDraw.ImageDraw, x: float, y: float, r: float, scale: float, size: int, fill) -> None:
    u, v = x * scale, size - y * scale
    draw.ellipse([u - r * scale, v - r * scale, u + r * scale, v + r * scale], fill=fill)


@cache
def _font(pixels: int) -> ImageFont.ImageFont:
    return ImageFont.load_default(size=pixels)
