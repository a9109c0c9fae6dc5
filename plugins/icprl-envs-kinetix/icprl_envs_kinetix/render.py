"""Drawing a Kinetix world: the 5×5 scene seen from the side, and the annotated view with `M1..` labels on motors
and `T1..` labels on thrusters (numbered by binding, the entries of the action vector)."""

from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw

from icprl_envs_kinetix.physics import ROLE_BLUE, ROLE_GREEN, ROLE_RED, KinetixWorld

SCENE = 5.0  # Kinetix's scene is 5×5 units
BACKGROUND = (235, 235, 230)
# (dynamic, fixed) fill per role: none, green, blue, red
ROLE_COLOURS = {
    0: ((150, 150, 150), (70, 70, 70)),
    ROLE_GREEN: ((60, 190, 60), (30, 120, 30)),
    ROLE_BLUE: ((60, 110, 230), (30, 60, 160)),
    ROLE_RED: ((220, 60, 50), (150, 30, 25)),
}
MOTOR_COLOUR = (240, 200, 40)
THRUSTER_COLOUR = (250, 140, 20)
LABEL_BOX = (255, 255, 255)


class SceneRenderer:
    """Renders one world at a fixed image size."""

    def __init__(self, world: KinetixWorld, size: tuple[int, int]) -> None:
        self.world = world
        self.height, self.width = size
        self.scale = self.width / SCENE
        level = world.level
        motor_slots = level.motor_bindings()
        thruster_slots = level.thruster_bindings()
        self.motor_labels = [
            (joint, f"M{motor_slots.index(joint.motor_binding) + 1}")
            for i, joint in ((i, level.env_state.joint[i]) for i in level.motor_joints())
        ]
        self.thruster_labels = [
            (level.env_state.thruster[i], f"T{thruster_slots.index(level.env_state.thruster[i].thruster_binding) + 1}")
            for i in level.active_thrusters()
        ]

    def _px(self, x: float, y: float) -> tuple[float, float]:
        return x * self.scale, (SCENE - y) * self.height / SCENE

    def _world_point(self, poses: list, index: int, local: tuple[float, float]) -> tuple[float, float]:
        x, y, angle = poses[index]
        c, s = math.cos(angle), math.sin(angle)
        return x + c * local[0] - s * local[1], y + s * local[0] + c * local[1]

    def raw(self, poses: list | None = None) -> np.ndarray:
        """The scene at `poses` (a `KinetixWorld.poses()` record; the world's current poses by default)."""
        poses = poses if poses is not None else self.world.poses()
        image = Image.new("RGB", (self.width, self.height), BACKGROUND)
        draw = ImageDraw.Draw(image)
        level = self.world.level
        for index, spec in enumerate(level.shapes):
            if not spec.active:
                continue
            colour = ROLE_COLOURS[spec.role][1 if spec.inverse_mass == 0 else 0]
            if level.is_polygon(index):
                points = [self._px(*self._world_point(poses, index, v)) for v in spec.vertices[: spec.n_vertices]]
                draw.polygon(points, fill=colour, outline=(40, 40, 40))
            else:
                x, y, angle = poses[index]
                cx, cy = self._px(x, y)
                r = spec.radius * self.scale
                draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=colour, outline=(40, 40, 40))
                # a spoke shows the circle's rotation
                draw.line((cx, cy, cx + r * math.cos(angle), cy - r * math.sin(angle)), fill=(40, 40, 40))
        for joint, _ in self.motor_labels:
            cx, cy = self._px(*self._world_point(poses, joint.a_index, joint.a_relative_pos))
            draw.ellipse((cx - 3, cy - 3, cx + 3, cy + 3), fill=MOTOR_COLOUR, outline=(40, 40, 40))
        for thruster, _ in self.thruster_labels:
            self._draw_thruster(draw, thruster, poses)
        return np.asarray(image, dtype=np.uint8)

    def _draw_thruster(self, draw: ImageDraw.ImageDraw, thruster, poses: list) -> None:
        base = self._world_point(poses, thruster.object_index, thruster.relative_position)
        angle = poses[thruster.object_index][2] + thruster.rotation
        # the flame points away from the push direction
        tail = (base[0] - 0.18 * math.cos(angle), base[1] - 0.18 * math.sin(angle))
        side = 0.07
        left = (tail[0] - side * math.sin(angle), tail[1] + side * math.cos(angle))
        right = (tail[0] + side * math.sin(angle), tail[1] - side * math.cos(angle))
        draw.polygon([self._px(*base), self._px(*left), self._px(*right)], fill=THRUSTER_COLOUR, outline=(40, 40, 40))

    def annotated(self, raw: np.ndarray) -> np.ndarray:
        """Labels on the current scene: `raw` must be `raw()` of the world's current poses."""
        poses = self.world.poses()
        image = Image.fromarray(raw)
        draw = ImageDraw.Draw(image)
        placed: list[tuple[float, float]] = []
        for joint, label in self.motor_labels:
            self._label(draw, self._px(*self._world_point(poses, joint.a_index, joint.a_relative_pos)), label, placed)
        for thruster, label in self.thruster_labels:
            base = self._world_point(poses, thruster.object_index, thruster.relative_position)
            self._label(draw, self._px(*base), label, placed)
        return np.asarray(image, dtype=np.uint8)

    def _label(self, draw: ImageDraw.ImageDraw, at: tuple[float, float], text: str, placed: list) -> None:
        x, y = at[0] + 5, at[1] - 16
        while any(abs(x - px) < 18 and abs(y - py) < 12 for px, py in placed):
            y += 12  # joints sharing a binding sit close together: stack their labels
        x = min(max(x, 0), self.width - 20)
        y = min(max(y, 0), self.height - 12)
        placed.append((x, y))
        box = draw.textbbox((x, y), text)
        draw.rectangle((box[0] - 2, box[1] - 1, box[2] + 2, box[3] + 1), fill=LABEL_BOX, outline=(0, 0, 0))
        draw.text((x, y), text, fill=(0, 0, 0))
