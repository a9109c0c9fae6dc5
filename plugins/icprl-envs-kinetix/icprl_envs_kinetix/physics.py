"""A Kinetix level as a pymunk world that follows Kinetix's (jax2d's) laws rather than pymunk's defaults.

Where pymunk and jax2d differ, jax2d's rule is reproduced (the reference README's last section names the choices a
measured trial found to matter):

- every Kinetix shape is its own body with the file's inverse mass and inertia; collision modes are shape filters
  (mode 0 collides only with mode 2, mode 1 with 1 and 2, mode 2 with all); shapes joined by active joints, directly or
  through others, never collide (Kinetix's collision matrix: one pymunk group per joint-connected component);
- friction per contact is 0.4·√(fa² + fb²) in Kinetix; pymunk multiplies per-shape values, so each shape gets
  √(0.4·√2·f), exact when the two frictions are equal (all official levels but a few) and the geometric mean otherwise;
- motors are Kinetix's soft law, an angular impulse `900·power·dt·I_axial·tanh(0.1·(ω_rel − 6·speed·a))`, weakened
  near joint limits; thrusters add `10·power·dt` of impulse along their direction; both act on the pose before the
  step and before the solver, as in jax2d; velocities are clipped as Kinetix clips them;
- fixed joints are a pivot plus a gear at the file's relative rotation; limits are rotary limit joints;
- a step's event is read on the pose before the step's integration: −1 when a green shape touches a red one, else +1
  when a green shape touches a blue one (red wins a tie).

Timing: chipmunk integrates positions at the start of a step and velocities after collision detection, jax2d the
other way round. The world therefore holds (x_{k−1}, v_k), a pose one substep behind the velocities, which makes
chipmunk's collision pass see exactly the pose jax2d tests for touching. Control impulses are added to the velocity
and subtracted from the pose times dt, so that they reach the solver without moving the pose first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk
from pymunk._chipmunk import lib as _cp

from icprl_envs_kinetix.level import Level

ROLE_NONE, ROLE_GREEN, ROLE_BLUE, ROLE_RED = 0, 1, 2, 3
EVENT_NONE, EVENT_GOAL, EVENT_RED, EVENT_NAN = 0, 1, -1, -2  # Kinetix also ends an episode on NaN state
MOTOR_VALUES = (0.0, 1.0, -1.0)  # Kinetix's MULTI_DISCRETE motor entry: 0 off, 1 forward, 2 reverse

_get_v, _set_v = _cp.cpBodyGetVelocity, _cp.cpBodySetVelocity
_get_p, _set_p = _cp.cpBodyGetPosition, _cp.cpBodySetPosition
_get_w, _set_w = _cp.cpBodyGetAngularVelocity, _cp.cpBodySetAngularVelocity
_get_angle, _set_angle = _cp.cpBodyGetAngle, _cp.cpBodySetAngle

# Collision modes as (category, mask) bit sets: mode 0 meets only mode 2, mode 1 meets 1 and 2, mode 2 meets all.
_MODE_FILTER = {0: (0b001, 0b100), 1: (0b010, 0b110), 2: (0b100, 0b111)}


@dataclass(frozen=True)
class _Motor:
    a: pymunk.Body
    b: pymunk.Body
    inv_ia: float
    inv_ib: float
    impulse: float  # base power · power · dt · axial mass
    speed: float  # motor speed · base motor speed
    binding: int
    rotation: float
    limits: tuple[float, float] | None


@dataclass(frozen=True)
class _Thruster:
    body: pymunk.Body
    inv_m: float
    inv_i: float
    offset: tuple[float, float]
    rotation: float
    impulse: float  # power · base thruster power · dt
    binding: int


def _components(n: int, pairs: list[tuple[int, int]]) -> list[int]:
    """Connected-component label of each of n shapes under the joint pairs (union-find)."""
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in pairs:
        parent[find(a)] = find(b)
    return [find(i) for i in range(n)]


class KinetixWorld:
    """One level's world. `step(motors, thrusters)` is one Kinetix env step (frame-skip substeps) and returns its
    event; motor and thruster values are per binding slot (motors −1/0/+1, thrusters 0..1)."""

    def __init__(self, level: Level) -> None:
        params, static = level.env_params, level.static_env_params
        self.level = level
        self.dt = params.dt
        self.frame_skip = static.frame_skip
        self.clip_v = params.clip_velocity
        self.clip_w = params.clip_angular_velocity
        self.motor_decay = params.motor_decay_coefficient
        self.motor_limit = params.motor_joint_limit
        space = pymunk.Space()
        space.gravity = level.env_state.gravity
        space.iterations = static.num_solver_iterations
        space.collision_slop = params.slop
        space.collision_bias = (1.0 - params.baumgarte_coefficient_collision) ** (1.0 / self.dt)
        self.space = space

        shapes = level.shapes
        joints = level.env_state.joint
        live_pairs = [
            (j.a_index, j.b_index) for j in joints if j.active and shapes[j.a_index].active and shapes[j.b_index].active
        ]
        component = _components(len(shapes), [(j.a_index, j.b_index) for j in joints if j.active])
        joined = {component[a] for pair in live_pairs for a in pair}
        friction_scale = params.base_friction * math.sqrt(2.0)

        self.bodies: list[pymunk.Body | None] = []
        self._dynamic: list[pymunk.Body] = []
        self.roles: list[int] = []
        for index, spec in enumerate(shapes):
            self.roles.append(spec.role if spec.active else ROLE_NONE)
            if not spec.active:
                self.bodies.append(None)
                continue
            if spec.inverse_mass == 0.0:
                body = pymunk.Body(body_type=pymunk.Body.STATIC)
                body.position = spec.position
                body.angle = spec.rotation
            else:
                moment = 1.0 / spec.inverse_inertia if spec.inverse_inertia > 0 else math.inf
                body = pymunk.Body(1.0 / spec.inverse_mass, moment)
                vx, vy = spec.velocity
                body.position = (spec.position[0] - vx * self.dt, spec.position[1] - vy * self.dt)
                body.angle = spec.rotation - spec.angular_velocity * self.dt
                body.velocity = spec.velocity
                body.angular_velocity = spec.angular_velocity
                self._dynamic.append(body)
            if level.is_polygon(index):
                shape: pymunk.Shape = pymunk.Poly(body, spec.vertices[: spec.n_vertices])
            else:
                shape = pymunk.Circle(body, spec.radius)
            shape.friction = math.sqrt(friction_scale * spec.friction)
            shape.elasticity = math.sqrt(spec.restitution)
            category, mask = _MODE_FILTER[spec.collision_mode]
            group = component[index] + 1 if component[index] in joined else 0
            shape.filter = pymunk.ShapeFilter(group=group, categories=category, mask=mask)
            shape.collision_type = self.roles[index]
            space.add(body, shape)
            self.bodies.append(body)

        self.motors: list[_Motor] = []
        for joint in joints:
            if not (joint.active and shapes[joint.a_index].active and shapes[joint.b_index].active):
                continue
            a, b = self.bodies[joint.a_index], self.bodies[joint.b_index]
            sa, sb = shapes[joint.a_index], shapes[joint.b_index]
            if sa.inverse_mass == 0.0 and sb.inverse_mass == 0.0:
                continue
            pivot = pymunk.PivotJoint(a, b, joint.a_relative_pos, joint.b_relative_pos)
            space.add(pivot)
            if joint.is_fixed_joint:
                space.add(pymunk.GearJoint(a, b, joint.rotation, 1.0))
                continue
            if joint.motor_has_joint_limits:
                space.add(
                    pymunk.RotaryLimitJoint(a, b, joint.min_rotation + joint.rotation, joint.max_rotation + joint.rotation)
                )
            if joint.motor_on:
                inv_ia, inv_ib = sa.inverse_inertia * (sa.inverse_mass > 0), sb.inverse_inertia * (sb.inverse_mass > 0)
                axial = 1.0 / (inv_ia + inv_ib) if inv_ia + inv_ib > 0 else 1.0
                limits = (joint.min_rotation, joint.max_rotation) if joint.motor_has_joint_limits else None
                self.motors.append(
                    _Motor(
                        a, b, inv_ia, inv_ib, params.base_motor_power * joint.motor_power * self.dt * axial,
                        joint.motor_speed * params.base_motor_speed, joint.motor_binding, joint.rotation, limits,
                    )
                )
        self.thrusters: list[_Thruster] = []
        for thruster in level.env_state.thruster:
            spec = shapes[thruster.object_index]
            if not thruster.active or not spec.active or spec.inverse_mass == 0.0:
                continue
            self.thrusters.append(
                _Thruster(
                    self.bodies[thruster.object_index], spec.inverse_mass, spec.inverse_inertia,
                    thruster.relative_position, thruster.rotation,
                    thruster.power * params.base_thruster_power * self.dt, thruster.thruster_binding,
                )
            )

        self._event = EVENT_NONE
        space.on_collision(ROLE_GREEN, ROLE_BLUE, pre_solve=self._touch_blue)
        space.on_collision(ROLE_GREEN, ROLE_RED, pre_solve=self._touch_red)
        self._goal_pairs = [
            (i, j)
            for i, ri in enumerate(self.roles)
            for j, rj in enumerate(self.roles)
            if i < j and ri * rj == ROLE_GREEN * ROLE_BLUE
        ]
        self.initial_distance = self.goal_distance()

    # ---- contact events -----------------------------------------------------------------------------------------
    def _touch_blue(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        if self._event == EVENT_NONE:
            self._event = EVENT_GOAL

    def _touch_red(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self._event = EVENT_RED

    # ---- stepping -----------------------------------------------------------------------------------------------
    def __del__(self) -> None:
        """Empty the space before pymunk frees it: the cycle collector frees bodies and spaces in any order, and a body
        freed before the space that lists it corrupts Chipmunk's memory (a segfault in pymunk's `Body.freebody`)."""
        if "space" in self.__dict__:
            self.space.remove(*self.space.constraints, *self.space.shapes, *self.space.bodies)

    def step(self, motors: tuple[float, ...], thrusters: tuple[float, ...]) -> int:
        """One env step: frame-skip substeps; the event of the first substep that had one, else EVENT_NAN when the
        state went NaN (Kinetix's other early end), else 0."""
        for _ in range(self.frame_skip):
            event = self.substep(motors, thrusters)
            if event != EVENT_NONE:
                return event
        for body in self._dynamic:
            p = _get_p(body._body)
            if p.x != p.x or p.y != p.y:
                return EVENT_NAN
        return EVENT_NONE

    def substep(self, motors: tuple[float, ...], thrusters: tuple[float, ...]) -> int:
        """One physics substep of dt; its touching event on the pose it started from."""
        self._apply_controls(motors, thrusters)
        self._event = EVENT_NONE
        self.space.step(self.dt)
        self._clip_velocities()
        return self._event

    def _apply_controls(self, motors: tuple[float, ...], thrusters: tuple[float, ...]) -> None:
        # chipmunk's C accessors directly: this runs every substep and pymunk's properties dominate its cost
        dt = self.dt
        spin: dict = {}
        push: dict = {}
        for m in self.motors:
            action = motors[m.binding]
            if action == 0.0:
                continue
            pa, pb = m.a._body, m.b._body
            wa, wb = _get_w(pa), _get_w(pb)
            power = m.impulse
            if m.limits is not None:
                relative = (_get_angle(pb) + wb * dt) - (_get_angle(pa) + wa * dt) - m.rotation
                lo, hi = m.limits[0] + self.motor_limit, m.limits[1] - self.motor_limit
                bias = relative - min(max(relative, lo), hi)
                if bias != 0.0 and math.copysign(1.0, bias) == math.copysign(1.0, action):
                    power *= max(0.0, 1.0 - abs(bias) / self.motor_limit)
            torque = power * math.tanh((wb - wa - m.speed * action) * self.motor_decay)
            if m.inv_ia:
                spin[pa] = spin.get(pa, 0.0) + torque * m.inv_ia
            if m.inv_ib:
                spin[pb] = spin.get(pb, 0.0) - torque * m.inv_ib
        for t in self.thrusters:
            value = thrusters[t.binding]
            if value == 0.0:
                continue
            ptr = t.body._body
            angle = _get_angle(ptr) + _get_w(ptr) * dt
            c, s = math.cos(angle), math.sin(angle)
            ox, oy = c * t.offset[0] - s * t.offset[1], s * t.offset[0] + c * t.offset[1]
            direction = angle + t.rotation
            dx, dy = math.cos(direction), math.sin(direction)
            force = t.impulse * value
            kick = push.setdefault(ptr, [0.0, 0.0])
            kick[0] += t.inv_m * dx * force
            kick[1] += t.inv_m * dy * force
            spin[ptr] = spin.get(ptr, 0.0) + t.inv_i * (ox * dy - oy * dx) * force
        for ptr, dw in spin.items():
            _set_w(ptr, _get_w(ptr) + dw)
            _set_angle(ptr, _get_angle(ptr) - dw * dt)
        for ptr, (dvx, dvy) in push.items():
            v, p = _get_v(ptr), _get_p(ptr)
            _set_v(ptr, (v.x + dvx, v.y + dvy))
            _set_p(ptr, (p.x - dvx * dt, p.y - dvy * dt))

    def _clip_velocities(self) -> None:
        """Kinetix clips velocities after its position update; here the pose is corrected by what was clipped off."""
        cv, cw, dt = self.clip_v, self.clip_w, self.dt
        for body in self._dynamic:
            ptr = body._body  # not kept on the world: cffi pointers cannot be deep-copied (the solver copies worlds)
            v = _get_v(ptr)
            vx, vy = v.x, v.y
            if vx > cv or vx < -cv or vy > cv or vy < -cv:
                nx, ny = min(max(vx, -cv), cv), min(max(vy, -cv), cv)
                _set_v(ptr, (nx, ny))
                p = _get_p(ptr)
                _set_p(ptr, (p.x + (vx - nx) * dt, p.y + (vy - ny) * dt))
            w = _get_w(ptr)
            if w > cw or w < -cw:
                nw = min(max(w, -cw), cw)
                _set_w(ptr, nw)
                _set_angle(ptr, _get_angle(ptr) + (w - nw) * dt)

    # ---- reading the state --------------------------------------------------------------------------------------
    def goal_distance(self) -> float:
        """Kinetix's dense-reward distance: the summed centre distance of every green–blue pair."""
        total = 0.0
        for i, j in self._goal_pairs:
            a, b = self.bodies[i].position, self.bodies[j].position
            total += math.hypot(a.x - b.x, a.y - b.y)
        return total

    def progress(self) -> float:
        """1 − green–blue distance / initial distance, clipped to 0..1."""
        if self.initial_distance <= 0.0:
            return 0.0
        return min(1.0, max(0.0, 1.0 - self.goal_distance() / self.initial_distance))

    def poses(self) -> list[tuple[float, float, float] | None]:
        """(x, y, angle) of every shape by global index (None for inactive ones): what a frame needs."""
        return [None if b is None else (b.position.x, b.position.y, b.angle) for b in self.bodies]
