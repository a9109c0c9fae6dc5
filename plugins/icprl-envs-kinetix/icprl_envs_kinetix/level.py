"""Kinetix level files (`env_state` / `env_params` / `static_env_params` JSON), validated with pydantic.

Level files are untrusted data: they are parsed into these models, never evaluated. Kinetix writes vectors as
`{"0": x, "1": y}` objects and vertex lists as `{"0": {...}, "1": {...}}`; both forms and plain lists are accepted.
Only the fields the simulation needs are kept; the rest of a Kinetix file (manifold caches, render flags) is ignored.
The project's own levels are written in the same format, so one model serves both (files are read in `tasks.py`).
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Vec2 = tuple[float, float]


def _as_list(value: Any) -> list[Any]:
    """Kinetix's `{"0": a, "1": b}` objects as lists, in index order."""
    if isinstance(value, dict):
        return [value[k] for k in sorted(value, key=int)]
    return list(value)


def _as_vec2(value: Any) -> Vec2:
    items = _as_list(value)
    if len(items) != 2:
        raise ValueError(f"a 2-vector needs 2 entries, got {len(items)}")
    return float(items[0]), float(items[1])


class _Model(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True)


class Shape(_Model):
    """One polygon or circle (Kinetix's RigidBody plus its role)."""

    position: Vec2
    rotation: float = 0.0
    velocity: Vec2 = (0.0, 0.0)
    angular_velocity: float = 0.0
    inverse_mass: float = Field(ge=0.0)
    inverse_inertia: float = Field(ge=0.0)
    friction: float = Field(default=1.0, ge=0.0)
    restitution: float = Field(default=0.0, ge=0.0)
    collision_mode: int = Field(default=1, ge=0, le=2)
    active: bool = True
    n_vertices: int = Field(default=4, ge=0, le=8)
    vertices: list[Vec2] = Field(default_factory=list)
    radius: float = Field(default=0.0, ge=0.0)
    role: int = Field(default=0, ge=0, le=3)
    density: float = 1.0

    @field_validator("position", "velocity", mode="before")
    @classmethod
    def _vec(cls, value: Any) -> Vec2:
        return _as_vec2(value)

    @field_validator("vertices", mode="before")
    @classmethod
    def _verts(cls, value: Any) -> list[Vec2]:
        return [_as_vec2(v) for v in _as_list(value)]


class Joint(_Model):
    """A revolute (optionally motorised, optionally limited) or fixed joint between two shapes by global index."""

    a_index: int = Field(ge=0)
    b_index: int = Field(ge=0)
    a_relative_pos: Vec2
    b_relative_pos: Vec2
    active: bool = True
    motor_speed: float = 0.0
    motor_power: float = 0.0
    motor_on: bool = False
    motor_has_joint_limits: bool = False
    min_rotation: float = 0.0
    max_rotation: float = 0.0
    is_fixed_joint: bool = False
    rotation: float = 0.0
    motor_binding: int = Field(default=0, ge=0)

    @field_validator("a_relative_pos", "b_relative_pos", mode="before")
    @classmethod
    def _vec(cls, value: Any) -> Vec2:
        return _as_vec2(value)


class Thruster(_Model):
    """A thruster on a shape: pushes along `rotation` (relative to the shape) with `power`."""

    object_index: int = Field(ge=0)
    relative_position: Vec2 = (0.0, 0.0)
    rotation: float = 0.0
    power: float = 0.0
    active: bool = False
    thruster_binding: int = Field(default=0, ge=0)

    @field_validator("relative_position", mode="before")
    @classmethod
    def _vec(cls, value: Any) -> Vec2:
        return _as_vec2(value)


class EnvState(_Model):
    polygon: list[Shape]
    circle: list[Shape] = Field(default_factory=list)
    joint: list[Joint] = Field(default_factory=list)
    thruster: list[Thruster] = Field(default_factory=list)
    gravity: Vec2 = (0.0, -9.81)

    @field_validator("gravity", mode="before")
    @classmethod
    def _vec(cls, value: Any) -> Vec2:
        return _as_vec2(value)


class EnvParams(_Model):
    """Kinetix's `EnvParams` (defaults are Kinetix's own)."""

    dt: float = Field(default=1 / 60, gt=0.0)
    slop: float = 0.01
    baumgarte_coefficient_collision: float = 0.2
    clip_velocity: float = 100.0
    clip_angular_velocity: float = 50.0
    base_motor_speed: float = 6.0
    base_motor_power: float = 900.0
    base_thruster_power: float = 10.0
    motor_decay_coefficient: float = 0.1
    motor_joint_limit: float = 0.1
    base_friction: float = 0.4
    max_timesteps: int = Field(default=256, ge=1)


class StaticEnvParams(_Model):
    num_solver_iterations: int = Field(default=10, ge=1, le=100)
    frame_skip: int = Field(default=2, ge=1, le=16)
    num_motor_bindings: int = Field(default=4, ge=1, le=16)
    num_thruster_bindings: int = Field(default=2, ge=1, le=16)
    num_static_fixated_polys: int = Field(default=4, ge=0)


class Level(_Model):
    """A whole Kinetix level file."""

    env_state: EnvState
    env_params: EnvParams = Field(default_factory=EnvParams)
    static_env_params: StaticEnvParams = Field(default_factory=StaticEnvParams)

    @model_validator(mode="after")
    def _indices_in_range(self) -> Level:
        n_shapes = len(self.env_state.polygon) + len(self.env_state.circle)
        for joint in self.env_state.joint:
            if joint.active and max(joint.a_index, joint.b_index) >= n_shapes:
                raise ValueError(f"joint refers to shape {max(joint.a_index, joint.b_index)} of {n_shapes}")
            if joint.active and joint.motor_binding >= self.static_env_params.num_motor_bindings:
                raise ValueError(f"motor binding {joint.motor_binding} out of range")
        for thruster in self.env_state.thruster:
            if thruster.active and thruster.object_index >= n_shapes:
                raise ValueError(f"thruster on shape {thruster.object_index} of {n_shapes}")
            if thruster.active and thruster.thruster_binding >= self.static_env_params.num_thruster_bindings:
                raise ValueError(f"thruster binding {thruster.thruster_binding} out of range")
        for poly in self.env_state.polygon:
            if poly.active and not 3 <= poly.n_vertices <= len(poly.vertices):
                raise ValueError(f"polygon with n_vertices={poly.n_vertices} and {len(poly.vertices)} vertices")
        return self

    @property
    def shapes(self) -> list[Shape]:
        """Shapes by Kinetix's global index: polygons first, then circles."""
        return [*self.env_state.polygon, *self.env_state.circle]

    def is_polygon(self, index: int) -> bool:
        return index < len(self.env_state.polygon)

    def motor_joints(self) -> list[int]:
        """Indices of the joints whose motor acts (Kinetix's rule: active, motor on, not fixed, both shapes active)."""
        shapes = self.shapes
        return [
            i
            for i, j in enumerate(self.env_state.joint)
            if j.active
            and j.motor_on
            and not j.is_fixed_joint
            and shapes[j.a_index].active
            and shapes[j.b_index].active
        ]

    def active_thrusters(self) -> list[int]:
        return [i for i, t in enumerate(self.env_state.thruster) if t.active]

    def motor_bindings(self) -> list[int]:
        """The motor binding slots that drive at least one motor, ascending."""
        return sorted({self.env_state.joint[i].motor_binding for i in self.motor_joints()})

    def thruster_bindings(self) -> list[int]:
        return sorted({self.env_state.thruster[i].thruster_binding for i in self.active_thrusters()})

    def deepphy_counts(self) -> tuple[int, int]:
        """DeepPHY's MOCK counts: every `motor_on` joint in the file, and every active thruster."""
        return sum(1 for j in self.env_state.joint if j.motor_on), len(self.active_thrusters())

