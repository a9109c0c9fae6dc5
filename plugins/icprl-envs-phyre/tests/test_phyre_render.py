"""The annotated grid is drawn once per image size and pasted: the same pixels as drawing it on every frame."""

import numpy as np
import pytest
from PIL import Image, ImageDraw

from icprl_envs_phyre.phyre.codec import GRID
from icprl_envs_phyre.phyre.render import GRID_COLOR, _font, annotate_grid, grid_masks, render_scene
from icprl_envs_phyre.phyre.tasks import task_set


def drawn_grid(raw: np.ndarray) -> np.ndarray:
    """The grid as it was drawn before it was cached: the lines, then the 64 labels as text, on the image itself."""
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


@pytest.mark.parametrize("size", [64, 77, 100, 256, 300, 512, 1023])
def test_the_cached_grid_equals_the_drawn_one(size):
    index, tasks = task_set()
    for task_id in index.ids("test")[:3]:
        raw = render_scene(tasks[task_id].scene, size)
        assert np.array_equal(annotate_grid(raw), drawn_grid(raw)), (size, task_id)


def test_the_grid_is_drawn_once_per_size():
    assert grid_masks(256) is grid_masks(256) and len(grid_masks(256)) == 1  # labels apart: one mask
    assert len(grid_masks(64)) > 1  # labels overlap at 64 px: the later ones are pasted after the earlier
