"""Top-down drawing of the table: cloth, cushions, pockets, and the balls in their 9-ball colours with numbers."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from icprl_envs_pool.physics import Physics

BALL_COLORS = {
    "cue": (245, 245, 240), "1": (250, 200, 20), "2": (20, 60, 200), "3": (220, 30, 30), "4": (110, 40, 150),
    "5": (245, 120, 20), "6": (20, 130, 60), "7": (130, 30, 30), "8": (20, 20, 20), "9": (250, 200, 20),
}
CLOTH, RAIL, POCKET = (30, 110, 60), (95, 55, 25), (10, 10, 10)
MARGIN = 0.07  # m of rail drawn around the playing area


@lru_cache(maxsize=1)
def _font() -> ImageFont.ImageFont:
    return ImageFont.load_default()


def _to_px(phys: Physics, size: tuple[int, int]):
    h, w = size
    tw, tl = phys.table.w + 2 * MARGIN, phys.table.l + 2 * MARGIN
    scale = min(w / tw, h / tl)
    ox, oy = (w - tw * scale) / 2, (h - tl * scale) / 2

    def px(x: float, y: float) -> tuple[float, float]:  # y up on the table, down in the image
        return ox + (x + MARGIN) * scale, oy + (tl - (y + MARGIN)) * scale

    return px, scale


def render_table(phys: Physics, balls: dict[str, tuple[float, float]], size: tuple[int, int],
                 labels: bool = False, aim: tuple[str, str] | None = None) -> np.ndarray:
    """An RGB image (size = (h, w)) of the table with `balls`. `labels` adds pocket names, `aim` a line from the
    cue ball to the target ball."""
    h, w = size
    img = Image.new("RGB", (w, h), (40, 40, 40))
    draw = ImageDraw.Draw(img)
    px, scale = _to_px(phys, size)
    tab = phys.table
    draw.rectangle([px(-MARGIN, tab.l + MARGIN), px(tab.w + MARGIN, -MARGIN)], fill=RAIL)
    draw.rectangle([px(0, tab.l), px(tab.w, 0)], fill=CLOTH)
    for pid, (cx, cy), r in zip(tab.pocket_ids, tab.pocket_xy, tab.pocket_r):
        x, y = px(cx, cy)
        draw.ellipse([x - r * scale, y - r * scale, x + r * scale, y + r * scale], fill=POCKET)
        if labels:
            draw.text((min(max(x - 6, 1), w - 14), min(max(y - 5, 1), h - 12)), pid, fill=(230, 230, 230), font=_font())
    for p1, p2 in zip(tab.linear_p1, tab.linear_p2):
        draw.line([px(*p1), px(*p2)], fill=(20, 80, 40), width=2)
    if aim and aim[0] in balls and aim[1] in balls:
        draw.line([px(*balls[aim[0]]), px(*balls[aim[1]])], fill=(200, 200, 200), width=1)
    R = phys.ball.R * scale
    for bid, (bx, by) in balls.items():
        x, y = px(bx, by)
        color = BALL_COLORS.get(bid, (200, 200, 200))
        draw.ellipse([x - R, y - R, x + R, y + R], fill=color, outline=(0, 0, 0))
        if bid == "9":
            draw.rectangle([x - R, y - R * 0.35, x + R, y + R * 0.35], fill=(250, 250, 250))
        if bid != "cue":
            ink = (0, 0, 0) if bid in ("1", "9", "5") else (255, 255, 255)
            draw.text((x - 3, y - 5), bid, fill=ink, font=_font())
    return np.asarray(img, dtype=np.uint8)
