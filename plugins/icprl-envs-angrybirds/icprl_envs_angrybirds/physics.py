"""The slingshot world on pymunk, with Science Birds' laws (see the reference README's "Laws" and `objects.py`).

Units are Science Birds' world units, +y up, 50 Hz fixed step, gravity 9.81 scaled per body, Box2D-style drag
v ← v / (1 + Δt·drag). What this module follows, and where it decides on its own:

* Launch law: a shot (angle θ in degrees, power p in [0, 1]) pulls the bird p·drag_radius (1 unit) from the rest point
  R = slingshot − SLING_SELECT_POS against θ and releases it; the impulse launch_force·pull gives
  **v0 = 10·p units/s along θ** for every bird (launch_force/mass = 10), gravity scale 0.48 from then on.
* Damage: when a contact begins, each block, pig and TNT in it loses |relative velocity| of life (a block hit by a bird
  loses that times the bird's multiplier for its material: blue 0.25 wood, 0 stone, 2 ice). Birds take no damage.
* Block strength: **the game's intent**, life 5 × material multiplier (wood 5, stone 10, ice 2.5). Science Birds'
  own code, by the quirk the reference README explains, starts every block at 5; `life_quirk=True` plays that.
* Explosions (TNT at 0 life, black bird, egg): every non-bird object whose collider is within radius 2 takes damage 3/d
  and an impulse 3/(2d) away from the point, d measured to its position (no line of sight), so TNT chains.
* Abilities fire at a fixed time after launch, as DeepPHY plays them: blue (split into three at +15°, +5°, −5°) and
  yellow (+8 units/s) at 0.3 s, black (explosion) at 2 s; white (egg down at 6 units/s, itself +10 up) at 1 s, our
  choice. Science Birds' rule applies too: only before the bird's first collision and once it is past the slingshot
  (x + width > R.x + 2·drag_radius); an ability whose time has come fires at the first step it is allowed. A black bird
  that collides first explodes 0.6 s after the collision (its animation event).
* Friction: materials' values (wood, stone 4, ice 0.74, others Unity's default 0.4), mixed as Box2D mixes them,
  sqrt(f1·f2) (each shape gets sqrt(f); pymunk multiplies). No bounciness anywhere.
* Birds don't collide with birds (the egg is on their layer) nor with the slingshot post; everything else collides.
  Waiting birds are drawn, not simulated. An object whose bounds leave x = ±width·17.5/2 is removed silently.
* After each shot the world runs until everything is at rest (all speeds below REST_SPEED, no pending ability or
  explosion) or SHOT_TIME_CAP seconds; the launched birds are then removed and the next bird goes onto the slingshot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pymunk

from icprl_envs_angrybirds.levels import Level
from icprl_envs_angrybirds.objects import Catalog, DEFAULT_FRICTION, Explosion, catalog

ITERATIONS = 30
COLLISION_SLOP = 0.005  # Box2D's linear slop; pymunk's default 0.1 is half a plank thick at this scale
REST_SPEED = 0.05  # units/s
REST_SPIN = 0.1  # rad/s
REST_CHECK_EVERY = 5  # steps
SHOT_TIME_CAP = 14.0  # s
MIN_SHOT_TIME = 0.5  # s
ABILITY_DELAY = {"split": 0.3, "boost": 0.3, "explosion": 2.0, "egg": 1.0}
BLACK_FUSE = 0.6  # s from the first collision to the explosion (bird_black_explode.anim event)
KILL_DEPTH = 30.0  # units below the ground: a body that fell off the world's end is gone

CAT_BIRD, CAT_SLING, CAT_SOLID = 0b001, 0b010, 0b100
BIRD_FILTER = pymunk.ShapeFilter(categories=CAT_BIRD, mask=CAT_SOLID)
SLING_FILTER = pymunk.ShapeFilter(categories=CAT_SLING, mask=CAT_SOLID)
SOLID_FILTER = pymunk.ShapeFilter(categories=CAT_SOLID, mask=CAT_BIRD | CAT_SLING | CAT_SOLID)

Pose = dict[int, tuple[float, float, float]]


@dataclass(eq=False)
class Thing:
    """One game object: what it is, its collider outline (local), its body, and its remaining life."""

    uid: int
    kind: str  # bird, egg, block, pig, tnt, platform
    type: str
    material: str | None
    vertices: tuple[tuple[float, float], ...]
    label: str
    body: pymunk.Body
    shape: pymunk.Poly
    life: float = math.inf
    alive: bool = True
    launched_at: float = 0.0
    collided_at: float | None = None
    ability_used: bool = False


@dataclass
class ShotReport:
    """What a shot did: events in words, the number of simulated steps, and the poses to draw keyframes from."""

    events: list[str] = field(default_factory=list)
    steps: int = 0
    poses: list[Pose] = field(default_factory=list)


def _velocity_update(gravity_scale: float, linear_drag: float, angular_drag: float):
    """Box2D's integration for one body: v ← (v + Δt·scale·g) / (1 + Δt·drag); angular likewise."""

    def update(body: pymunk.Body, gravity, damping: float, dt: float) -> None:
        vx, vy = body.velocity
        gy = gravity[1] * gravity_scale
        body.velocity = (vx / (1 + dt * linear_drag), (vy + dt * gy) / (1 + dt * linear_drag))
        if angular_drag:
            body.angular_velocity = body.angular_velocity / (1 + dt * angular_drag)

    return update


class World:
    """A level in play: build it, `shoot` its birds one at a time, read pigs and birds left."""

    def __init__(self, level: Level, life_quirk: bool = False) -> None:
        self.level = level
        self.catalog: Catalog = catalog()
        self.life_quirk = life_quirk
        self.space = pymunk.Space()
        self.space.gravity = (0.0, -self.catalog.gravity)
        self.space.iterations = ITERATIONS
        self.space.collision_slop = COLLISION_SLOP
        self.space.on_collision(begin=self._on_contact)
        self.things: dict[int, Thing] = {}
        self._thing_of: dict[pymunk.Shape, Thing] = {}
        self._pending_deaths: list[Thing] = []
        self._pending_eggs: list[Thing] = []
        self._events: list[str] | None = None
        self.time = 0.0
        self.half_width = level.width * self.catalog.level_size[0] / 2
        sx, sy = level.slingshot
        self.rest_point = (sx - self.catalog.sling_select[0], sy - self.catalog.sling_select[1])
        self.birds_left: list[str] = list(level.birds)
        self.shots = 0
        self._labels: dict[str, int] = {}
        self._build_static()
        for obj in level.objects:
            self._add_object(obj)
        self.pigs_total = sum(1 for t in self.things.values() if t.kind == "pig")

    # ---- building ----------------------------------------------------------------------------------------------
    def _build_static(self) -> None:
        top = self.catalog.ground_top
        margin = self.half_width + 2.0
        ground = pymunk.Poly(self.space.static_body, [(-margin, top - 4.4), (margin, top - 4.4), (margin, top),
                                                      (-margin, top)], radius=0.0)
        ground.friction = math.sqrt(DEFAULT_FRICTION)
        ground.filter = SOLID_FILTER
        sx, sy = self.level.slingshot
        post = pymunk.Poly(self.space.static_body, [(sx + x, sy + y) for x, y in self.catalog.slingshot_post])
        post.friction = math.sqrt(DEFAULT_FRICTION)
        post.filter = SLING_FILTER
        self.space.add(ground, post)

    def _label(self, prefix: str) -> str:
        self._labels[prefix] = self._labels.get(prefix, 0) + 1
        return f"{prefix}{self._labels[prefix]}"

    def _spawn(self, kind: str, type_: str, material: str | None, vertices, mass: float | None, position,
               rotation_deg: float, life: float, friction: float, label: str, motion=(1.0, 0.0, 0.0),
               body_type=pymunk.Body.DYNAMIC, shape_filter=SOLID_FILTER) -> Thing:
        body = pymunk.Body(body_type=body_type)
        body.position = position
        body.angle = math.radians(rotation_deg)
        shape = pymunk.Poly(body, vertices)
        if mass is not None:
            shape.mass = mass
            body.velocity_func = _velocity_update(*motion)
        shape.friction = math.sqrt(friction)
        shape.elasticity = 0.0
        shape.filter = shape_filter
        self.space.add(body, shape)
        thing = Thing(len(self.things), kind, type_, material, tuple(vertices), label, body, shape, life=life)
        self.things[thing.uid] = thing
        self._thing_of[shape] = thing
        return thing

    def _add_object(self, obj) -> Thing:
        cat = self.catalog
        if obj.kind == "Block":
            spec = cat.blocks[obj.type]
            life = spec.life if self.life_quirk else spec.life * cat.life_multiplier[obj.material]
            return self._spawn("block", obj.type, obj.material, spec.vertices, spec.mass, (obj.x, obj.y), obj.rotation,
                               life, cat.friction[obj.material], self._label("B"),
                               (spec.gravity_scale, spec.linear_drag, spec.angular_drag))
        if obj.kind == "Pig":
            spec = cat.pigs[obj.type]
            return self._spawn("pig", obj.type, None, spec.vertices, spec.mass, (obj.x, obj.y), obj.rotation,
                               spec.life, DEFAULT_FRICTION, self._label("P"),
                               (spec.gravity_scale, spec.linear_drag, spec.angular_drag))
        if obj.kind == "TNT":
            spec = cat.tnt
            return self._spawn("tnt", "TNT", None, spec.vertices, spec.mass, (obj.x, obj.y), obj.rotation, spec.life,
                               DEFAULT_FRICTION, self._label("T"),
                               (spec.gravity_scale, spec.linear_drag, spec.angular_drag))
        w, h = cat.platform_size * obj.scale_x / 2, cat.platform_size * obj.scale_y / 2
        return self._spawn("platform", "Platform", None, [(-w, -h), (w, -h), (w, h), (-w, h)], None, (obj.x, obj.y),
                           obj.rotation, math.inf, DEFAULT_FRICTION, self._label("L"),
                           body_type=pymunk.Body.KINEMATIC)

    # ---- state -------------------------------------------------------------------------------------------------
    def __del__(self) -> None:
        """Empty the space before pymunk frees it: the cycle collector frees bodies and spaces in any order, and a body
        freed before the space that lists it corrupts Chipmunk's memory (a segfault in pymunk's `Body.freebody`)."""
        if "space" in self.__dict__:
            self.space.remove(*self.space.constraints, *self.space.shapes, *self.space.bodies)

    def alive(self, kind: str) -> list[Thing]:
        return [t for t in self.things.values() if t.alive and t.kind == kind]

    @property
    def pigs_left(self) -> int:
        return sum(1 for t in self.things.values() if t.alive and t.kind == "pig")

    @property
    def solved(self) -> bool:
        return self.pigs_left == 0

    def progress(self) -> float:
        return 1.0 if self.pigs_total == 0 else 1.0 - self.pigs_left / self.pigs_total

    def pose(self) -> Pose:
        return {t.uid: (t.body.position.x, t.body.position.y, t.body.angle) for t in self.things.values() if t.alive}

    # ---- the laws ----------------------------------------------------------------------------------------------
    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        a, b = (self._thing_of.get(s) for s in arbiter.shapes)
        if (a is not None and not a.alive) or (b is not None and not b.alive):
            arbiter.process_collision = False
            return
        va = a.body.velocity if a else pymunk.Vec2d(0, 0)
        vb = b.body.velocity if b else pymunk.Vec2d(0, 0)
        speed = abs(va - vb)
        self._collide(a, b, speed)
        self._collide(b, a, speed)

    def _collide(self, target: Thing | None, other: Thing | None, speed: float) -> None:
        if target is None:
            return
        if target.kind in ("bird", "egg"):
            if target.collided_at is None:
                target.collided_at = self.time
            if target.kind == "egg" and target not in self._pending_eggs:
                self._pending_eggs.append(target)  # bodies can't be removed inside the solver's callback
            return
        if target.kind == "platform":
            return
        damage = speed
        if target.kind == "block" and other is not None and other.kind == "bird":
            damage *= self.catalog.birds[other.type].multipliers[target.material]
        self._damage(target, damage)

    def _damage(self, target: Thing, amount: float) -> None:
        if not target.alive or target.kind in ("bird", "egg", "platform") or amount <= 0:
            return
        target.life -= amount
        if target.life <= 0 and target not in self._pending_deaths:
            self._pending_deaths.append(target)

    def _explode(self, source: Thing, law: Explosion) -> None:
        """ABTNT.Explode: damage D/d and impulse P/(2d) to every non-bird object overlapping the radius."""
        if source.kind != "tnt" and source.alive:
            self._kill(source, None)
        point = source.body.position
        self._say(f"{source.label if source.kind == 'tnt' else source.type} exploded.")
        for thing in list(self.things.values()):
            if thing is source or not thing.alive or thing.kind in ("bird", "egg", "platform"):
                continue
            if thing.shape.point_query(point).distance > law.radius:
                continue
            offset = thing.body.position - point
            d = max(abs(offset), 1e-3)
            self._damage(thing, law.damage / d)
            thing.body.apply_impulse_at_world_point(offset / d * (law.power / (2 * d)),
                                                    thing.body.local_to_world(thing.body.center_of_gravity))

    def _kill(self, thing: Thing, cause: str | None) -> None:
        thing.alive = False
        self.space.remove(thing.body, thing.shape)
        if cause:
            self._say(cause)

    def _settle_deaths(self) -> None:
        while self._pending_deaths:
            thing = self._pending_deaths.pop(0)
            if not thing.alive:
                continue
            if thing.kind == "tnt":
                self._kill(thing, None)
                self._explode(thing, self.catalog.tnt_explosion)
            elif thing.kind == "pig":
                self._kill(thing, f"Pig {thing.label} destroyed.")
            else:
                self._kill(thing, f"Block {thing.label} ({thing.material} {thing.type}) broken.")

    def _say(self, sentence: str) -> None:
        if self._events is not None:
            self._events.append(sentence)

    def _remove_strays(self) -> None:
        floor = self.catalog.ground_top - KILL_DEPTH
        for thing in self.things.values():
            if not thing.alive or thing.kind == "platform":
                continue
            bb = thing.shape.bb
            if bb.left > self.half_width or bb.right < -self.half_width or bb.top < floor:
                self._kill(thing, f"{thing.label} left the level." if thing.kind == "pig" else None)

    def _abilities(self) -> None:
        for bird in self.alive("bird"):
            if bird.ability_used:
                if bird.type == "BirdBlack" and bird.collided_at is not None and \
                        self.time - bird.collided_at >= BLACK_FUSE - 1e-9:
                    self._explode(bird, self._black_law())
                continue
            kind = self.catalog.birds[bird.type].ability["kind"]
            if kind == "none":
                continue
            if bird.collided_at is not None:
                bird.ability_used = True  # too late for the click; a black bird's fuse is lit by the collision
                continue
            past_sling = bird.body.position.x + bird.shape.bb.right - bird.shape.bb.left > \
                self.rest_point[0] + 2 * self.catalog.birds[bird.type].drag_radius
            if self.time - bird.launched_at >= ABILITY_DELAY[kind] - 1e-9 and past_sling:
                bird.ability_used = True
                self._use_ability(bird, kind)

    def _black_law(self) -> Explosion:
        ability = self.catalog.birds["BirdBlack"].ability
        return Explosion(ability["explosion_area_radius"], ability["explosion_power"], ability["explosion_damage"])

    def _use_ability(self, bird: Thing, kind: str) -> None:
        spec = self.catalog.birds[bird.type]
        v = bird.body.velocity
        if kind == "boost":
            bird.body.velocity = v + v.normalized() * (spec.ability["special_attack_force"] / spec.body.mass)
            self._say("Yellow bird sped up.")
        elif kind == "explosion":
            self._explode(bird, self._black_law())
        elif kind == "egg":
            egg_spec = self.catalog.egg
            egg = self._spawn("egg", "Egg", None, egg_spec.vertices, egg_spec.mass, bird.body.position, 0.0,
                              math.inf, DEFAULT_FRICTION, self._label("E"),
                              (egg_spec.gravity_scale, egg_spec.linear_drag, egg_spec.angular_drag),
                              shape_filter=BIRD_FILTER)
            egg.body.velocity = self._box2d_phase((0.0, -spec.ability["egg_force"] / egg_spec.mass),
                                                  egg_spec.gravity_scale)
            bird.body.velocity = (v.x, v.y + spec.ability["push_up_force"] / spec.body.mass)
            self._say("White bird dropped its egg.")
        elif kind == "split":
            step = spec.ability["angle_between_birds_deg"]
            count = spec.ability["children_amount"]
            position = bird.body.position
            self._kill(bird, None)
            for i in range(count):
                turn = step * 0.5 * count - step * i  # +15, +5, -5: the fan is not centred (ABBBirdBlue)
                child = self._spawn_bird(bird.type, position, v.rotated_degrees(turn))
                child.body.velocity = v.rotated_degrees(turn)  # the parent's velocity is already in phase
                child.ability_used = True
            self._say("Blue bird split into three.")

    def _spawn_bird(self, kind: str, position, velocity) -> Thing:
        spec = self.catalog.birds[kind]
        vertices = [(x * spec.scale, y * spec.scale) for x, y in spec.body.vertices]
        bird = self._spawn("bird", kind, None, vertices, spec.body.mass, position, 0.0, math.inf, DEFAULT_FRICTION,
                           self._label("Bird"), (spec.launch_gravity_scale, 0.0, spec.body.angular_drag),
                           shape_filter=BIRD_FILTER)
        bird.body.velocity = self._box2d_phase(velocity, spec.launch_gravity_scale)
        bird.launched_at = self.time
        return bird

    def _box2d_phase(self, velocity, gravity_scale: float) -> tuple[float, float]:
        """A new body's velocity one gravity step ahead: Chipmunk moves positions before it applies gravity, Box2D
        after, so this makes a free flight follow Box2D's (Science Birds') integration exactly."""
        vx, vy = velocity
        return (vx, vy - self.catalog.gravity * gravity_scale * self.catalog.dt)

    # ---- play --------------------------------------------------------------------------------------------------
    def launch_velocity(self, kind: str, angle_deg: float, power: float) -> tuple[tuple[float, float], tuple]:
        """Release point and initial velocity of a shot (the launch law in the module docstring)."""
        spec = self.catalog.birds[kind]
        pull = min(max(power, 0.0), 1.0) * spec.drag_radius
        c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
        rx, ry = self.rest_point
        speed = pull * spec.launch_force / spec.body.mass
        return (rx - pull * c, ry - pull * s), (speed * c, speed * s)

    def step(self) -> None:
        self.space.step(self.catalog.dt)
        self.time += self.catalog.dt
        while self._pending_eggs:
            egg = self._pending_eggs.pop(0)
            if egg.alive:
                self._explode(egg, self.catalog.egg_explosion)
        self._abilities()
        self._settle_deaths()
        self._remove_strays()

    def at_rest(self) -> bool:
        for thing in self.things.values():
            if thing.alive and thing.body.body_type == pymunk.Body.DYNAMIC:
                if abs(thing.body.velocity) > REST_SPEED or abs(thing.body.angular_velocity) > REST_SPIN:
                    return False
                if thing.kind == "bird" and thing.type == "BirdBlack" and thing.collided_at is not None:
                    return False  # its fuse is burning
                if thing.kind == "egg":
                    return False
        return True

    def shoot(self, angle_deg: float, power: float, record_poses: bool = False) -> ShotReport:
        """Launch the next bird and run the world until it settles. Without birds left, the world just settles."""
        report = ShotReport()
        self._events = report.events
        if self.birds_left:
            kind = self.birds_left.pop(0)
            self.shots += 1
            start, velocity = self.launch_velocity(kind, angle_deg, power)
            self._spawn_bird(kind, start, velocity)
            self._say(f"{kind[4:]} bird launched at {angle_deg:g} degrees, power {power:.2f}.")
        self.run_until_rest(report, record_poses)
        self._events = None
        return report

    def idle(self, record_poses: bool = False) -> ShotReport:
        """The shot's window with no shot: the world only settles (an invalid action uses the bird's turn)."""
        report = ShotReport()
        self._events = report.events
        if self.birds_left:
            self.birds_left.pop(0)
        self.run_until_rest(report, record_poses)
        self._events = None
        return report

    def run_until_rest(self, report: ShotReport, record_poses: bool) -> None:
        start = self.time
        while self.time - start < SHOT_TIME_CAP - 1e-9:
            self.step()
            report.steps += 1
            if record_poses:
                report.poses.append(self.pose())
            if report.steps % REST_CHECK_EVERY == 0 and self.time - start >= MIN_SHOT_TIME and self.at_rest():
                break
        for bird in self.alive("bird") + self.alive("egg"):
            self._kill(bird, None)
