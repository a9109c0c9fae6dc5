"""A PHYRE scene as data: bodies, shapes, goal and the user ball, validated on the way in (level files are untrusted).

The schema is the reference one (`shared/reference/phyre/README.md`): PHYRE pixels, origin bottom-left, y up, polygon
vertices in the body frame, counter-clockwise and convex. This module also holds the geometry PHYRE applies to a ball
action before it simulates anything: the range check, the quantization and the occlusion test.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from icprl_envs_phyre.phyre.codec import CELLS, RADII

SCENE_SIZE = 256
MAX_RADIUS_PX = 32.0  # 256 // 8
MIN_RADIUS_PX = 2.0
OCCLUSION_EPS = 1e-5  # PHYRE's slack in the overlap test: merely touching is allowed

Unit = Annotated[float, Field(ge=0.0, le=1.0)]  # a component of PHYRE's normalized ball action
Cell = Annotated[int, Field(ge=1, le=CELLS)]
Radius = Annotated[int, Field(ge=1, le=RADII)]
Color = Literal["white", "red", "green", "blue", "purple", "gray", "black", "light_red"]
ShapeType = Literal["ball", "bar", "jar", "standingsticks", "undefined"]


class Circle(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    radius: float = Field(gt=0.0, le=4 * SCENE_SIZE)


class Shape(BaseModel):
    """One fixture: a convex polygon (body frame, CCW) or a circle centred on the body."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    polygon: list[tuple[float, float]] | None = Field(default=None, min_length=3, max_length=8)
    circle: Circle | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> "Shape":
        if (self.polygon is None) == (self.circle is None):
            raise ValueError("a shape is either a polygon or a circle")
        if self.polygon is not None and _signed_area(np.asarray(self.polygon)) <= 0:
            raise ValueError("polygon vertices must be counter-clockwise with a positive area")
        return self


class Body(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    dynamic: bool
    position: tuple[float, float]
    angle: float = 0.0
    color: Color
    shape_type: ShapeType = "undefined"
    diameter: float = 0.0
    shapes: list[Shape] = Field(min_length=1, max_length=8)

    @property
    def is_single_circle(self) -> bool:
        return len(self.shapes) == 1 and self.shapes[0].circle is not None

    def world_polygons(self) -> list[np.ndarray]:
        """The polygon shapes in scene coordinates, (n, 2) float64 each."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        rot = np.array([[c, -s], [s, c]])
        return [np.asarray(sh.polygon) @ rot.T + self.position for sh in self.shapes if sh.polygon is not None]

    def circle_radii(self) -> list[float]:
        return [sh.circle.radius for sh in self.shapes if sh.circle is not None]


class SceneSpec(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    width: int = SCENE_SIZE
    height: int = SCENE_SIZE
    bodies: list[Body] = Field(min_length=1, max_length=256)


class Goal(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    body_a: int = Field(ge=0)
    body_b: int = Field(ge=0)
    relation: Literal["touching"] = "touching"


class Task(BaseModel):
    """One task: the scene, the goal, and what is known about its solutions (reference data or our own solver)."""

    model_config = ConfigDict(frozen=True, extra="ignore")
    task_id: str = Field(pattern=r"^\d{5}:\d{3}$")
    template: str = Field(pattern=r"^\d{5}$")
    description: str = ""
    goal: Goal
    scene: SceneSpec
    solutions: list[tuple[Unit, Unit, Unit]] = Field(default_factory=list)
    solving_actions: list[tuple[Cell, Radius]] = Field(default_factory=list)  # `solutions` as (cell, radius), if known

    @model_validator(mode="after")
    def _goal_in_scene(self) -> "Task":
        n = len(self.scene.bodies)
        if self.goal.body_a >= n or self.goal.body_b >= n or self.goal.body_a == self.goal.body_b:
            raise ValueError(f"goal bodies {self.goal.body_a}, {self.goal.body_b} do not name two of {n} bodies")
        return self


class UserBall(BaseModel):
    """The quantized ball PHYRE adds for an action: integer centre, integer radius, in pixels."""

    model_config = ConfigDict(frozen=True)
    x: int
    y: int
    radius: int


class ActionRejected(ValueError):
    """A ball action PHYRE would not simulate (out of the scene, or overlapping a body)."""


def ball_from_normalized(a0: float, a1: float, a2: float) -> UserBall:
    """PHYRE's ball action mapper: range check on the unrounded floats, then int() for x, y and round() for r."""
    if not all(0.0 <= v <= 1.0 for v in (a0, a1, a2)):
        raise ActionRejected(f"action ({a0}, {a1}, {a2}) has a component outside [0, 1]")
    x, y, r = a0 * (SCENE_SIZE - 1), a1 * (SCENE_SIZE - 1), MIN_RADIUS_PX + a2 * (MAX_RADIUS_PX - MIN_RADIUS_PX)
    if not (r <= x <= SCENE_SIZE - r and r <= y <= SCENE_SIZE - r):
        raise ActionRejected(f"the ball (x={x:.1f}, y={y:.1f}, r={r:.1f} px) does not fit inside the scene")
    return UserBall(x=int(x), y=int(y), radius=round(r))


class OcclusionTest:
    """PHYRE's occlusion test against one scene, with the scene's shapes in world coordinates computed once."""

    def __init__(self, scene: SceneSpec) -> None:
        self.polygons = [(i, poly) for i, body in enumerate(scene.bodies) for poly in body.world_polygons()]
        # A bounding circle per polygon rejects most far-away shapes without the exact test.
        centres = [poly.mean(axis=0) for _, poly in self.polygons]
        reach = [np.max(np.hypot(*(poly - c).T)) for (_, poly), c in zip(self.polygons, centres)]
        self.bounds = np.array([[*c, r] for c, r in zip(centres, reach)]).reshape(-1, 3)
        self.circles = [
            (i, np.asarray(body.position, dtype=np.float64), r)
            for i, body in enumerate(scene.bodies)
            for r in body.circle_radii()
        ]

    def overlapping_body(self, centre: tuple[float, float], radius: float) -> int | None:
        """Index of the first body the ball overlaps, or None when the ball is free (touching is allowed)."""
        p = np.asarray(centre, dtype=np.float64)
        near = np.hypot(self.bounds[:, 0] - p[0], self.bounds[:, 1] - p[1]) <= self.bounds[:, 2] + radius + 1.0
        hits = [i for (i, poly), close in zip(self.polygons, near) if close and _polygon_overlaps(poly, p, radius)]
        hits += [i for i, c, r in self.circles if math.hypot(*(p - c)) + OCCLUSION_EPS < radius + r]
        return min(hits) if hits else None


def _polygon_overlaps(poly: np.ndarray, p: np.ndarray, radius: float) -> bool:
    return _strictly_inside(poly, p) or _distance_to_boundary(poly, p) + OCCLUSION_EPS < radius


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _strictly_inside(poly: np.ndarray, p: np.ndarray) -> bool:
    edges = np.roll(poly, -1, axis=0) - poly
    rel = p - poly
    return bool(np.all(edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] > 0))


def _distance_to_boundary(poly: np.ndarray, p: np.ndarray) -> float:
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    closest = a + t[:, None] * ab
    return float(np.min(np.hypot(*(p - closest).T)))
