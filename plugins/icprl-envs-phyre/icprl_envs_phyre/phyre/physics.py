"""PHYRE's ball-tier simulator on Box2D 2.3 (the engine PHYRE itself runs), with PHYRE's conventions.

Constants come from PHYRE's `src/simulator/*.{h,cpp}` as the reference README lists them. Lengths are divided by
6 px/m in float32, as PHYRE's C++ does, before they reach Box2D. Bodies are created in scene order with the user ball
last. A run ends when the goal relation has held for 180 consecutive steps, after 1000 steps, or as soon as every
dynamic body sleeps: nothing can move after that, so the outcome is already known.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field

import Box2D
import numpy as np

from icprl_envs_phyre.phyre.scene import Body, Goal, SceneSpec, UserBall

PIXELS_PER_METRE = np.float32(6.0)
GRAVITY = (0.0, -9.8)
DENSITY = 0.25
FRICTION = 0.5
RESTITUTION = 0.2
LINEAR_DAMPING = 0.0
ANGULAR_DAMPING = 0.01
TIME_STEP = 1.0 / 60.0
VELOCITY_ITERATIONS = 15
POSITION_ITERATIONS = 20
MAX_STEPS = 1000
SUCCESS_STEPS = 180
BALL_TOUCH_SLACK_PX = 0.1  # two goal balls touch when centre distance < r_a + r_b + 0.1 px
SLEEP_CHECK_EVERY = 10  # steps between all-asleep checks; the outcome does not depend on it
# Tags on fixtures (read by the filter) and bodies (read when walking the goal body's contacts): comparing small ints
# is much cheaper than comparing Box2D's Python proxies.
GOAL_A, GOAL_B, OTHER = 1, 2, 4
GOAL_PAIR = GOAL_A + GOAL_B


def to_metres(value: float) -> float:
    """PHYRE's pixel → metre conversion, in float32 as its C++ computes it."""
    return float(np.float32(value) / PIXELS_PER_METRE)


@dataclass
class Pose:
    """Where each body is at one step, in pixels and radians (for rendering keyframes)."""

    positions: np.ndarray  # (n, 2)
    angles: np.ndarray  # (n,)


@dataclass
class SimulationResult:
    solved: bool
    steps: int
    first_touch_step: int | None
    all_asleep_step: int | None
    poses: list[Pose] = field(default_factory=list)


class GoalPairWatch(Box2D.b2ContactFilter):
    """Notices when Box2D creates a contact between the two goal bodies, so the run polls them only while one exists.

    Box2D asks the filter about every new broad-phase pair before it creates the contact (rarely: a few per run). Two
    fixtures can only touch, and two goal balls only come within PHYRE's distance threshold (0.1 px, under Box2D's
    0.1 m AABB margin), while such a contact exists. Always answering True keeps Box2D's default filtering (no
    fixture here sets filter data), so the physics is unchanged.
    """

    def __init__(self) -> None:
        super().__init__()
        self.armed = False

    def ShouldCollide(self, fixture_a, fixture_b):  # noqa: N802 (Box2D's name)
        if not self.armed:
            self.armed = fixture_a.userData + fixture_b.userData == GOAL_PAIR
        return True



class CompiledScene:
    """A scene's Box2D body and fixture definitions, built once per task and reused for every simulation of it."""

    def __init__(self, scene: SceneSpec, goal: Goal) -> None:
        tags = [GOAL_A if i == goal.body_a else GOAL_B if i == goal.body_b else OTHER for i in range(len(scene.bodies))]
        self.bodies = [self._definitions(body, tag) for body, tag in zip(scene.bodies, tags)]
        spec_a, spec_b = scene.bodies[goal.body_a], scene.bodies[goal.body_b]
        self.goal = goal
        self.ball_pair_reach: float | None = None
        if spec_a.is_single_circle and spec_b.is_single_circle:
            reach_px = spec_a.shapes[0].circle.radius + spec_b.shapes[0].circle.radius + BALL_TOUCH_SLACK_PX
            self.ball_pair_reach = to_metres(reach_px)

    @staticmethod
    def _definitions(spec: Body, tag: int) -> tuple[Box2D.b2BodyDef, list[Box2D.b2FixtureDef]]:
        body_def = Box2D.b2BodyDef(
            type=Box2D.b2_dynamicBody if spec.dynamic else Box2D.b2_staticBody,
            position=(to_metres(spec.position[0]), to_metres(spec.position[1])),
            angle=float(np.float32(spec.angle)),
            linearDamping=LINEAR_DAMPING,
            angularDamping=ANGULAR_DAMPING,
            userData=tag,
        )
        fixtures = []
        for shape in spec.shapes:
            if shape.circle is not None:
                b2shape = Box2D.b2CircleShape(radius=to_metres(shape.circle.radius))
            else:
                b2shape = Box2D.b2PolygonShape(vertices=[(to_metres(x), to_metres(y)) for x, y in shape.polygon])
            fixtures.append(_fixture(b2shape, DENSITY if spec.dynamic else 0.0, tag))
        return body_def, fixtures


def _fixture(shape: Box2D.b2Shape, density: float, tag: int) -> Box2D.b2FixtureDef:
    return Box2D.b2FixtureDef(
        shape=shape, density=density, friction=FRICTION, restitution=RESTITUTION, userData=tag
    )


class PhyreWorld:
    """One Box2D world built from a compiled scene plus an optional user ball; `run()` simulates it once."""

    def __init__(self, compiled: CompiledScene, ball: UserBall | None = None) -> None:
        self.watch = GoalPairWatch()
        self.world = Box2D.b2World(gravity=GRAVITY, doSleep=True, contactFilter=self.watch)
        self.bodies = []
        for body_def, fixtures in compiled.bodies:
            body = self.world.CreateBody(body_def)
            for fixture in fixtures:
                body.CreateFixture(fixture)
            self.bodies.append(body)
        if ball is not None:
            body = self.world.CreateBody(
                Box2D.b2BodyDef(
                    type=Box2D.b2_dynamicBody,
                    position=(to_metres(ball.x), to_metres(ball.y)),
                    linearDamping=LINEAR_DAMPING,
                    angularDamping=ANGULAR_DAMPING,
                    userData=OTHER,
                )
            )
            body.CreateFixture(_fixture(Box2D.b2CircleShape(radius=to_metres(ball.radius)), DENSITY, OTHER))
            self.bodies.append(body)
        self.dynamic = [b for b in self.bodies if b.type == Box2D.b2_dynamicBody]
        self.goal_a, self.goal_b = self.bodies[compiled.goal.body_a], self.bodies[compiled.goal.body_b]
        self.ball_pair_reach = compiled.ball_pair_reach

    def goal_holds(self) -> bool:
        """PHYRE's "touching": a touching Box2D contact between the goal bodies (distance test for two balls).

        Exact at every step, but walks the contact list only while the goal bodies share a contact (see
        `GoalPairWatch`); once they share none, it waits for the filter to report a new one.
        """
        if not self.watch.armed:
            return False
        shared, touching = False, False
        for edge in self.goal_a.contacts:
            if edge.other.userData == GOAL_B:
                shared = True
                touching = touching or edge.contact.touching
        if not shared:
            self.watch.armed = False
            return False
        if self.ball_pair_reach is not None:
            pa, pb = self.goal_a.position, self.goal_b.position
            return math.hypot(pa[0] - pb[0], pa[1] - pb[1]) < self.ball_pair_reach
        return touching

    def all_asleep(self) -> bool:
        return not any(b.awake for b in self.dynamic)

    def pose(self) -> Pose:
        positions = np.array([(b.position[0], b.position[1]) for b in self.bodies], dtype=np.float64)
        return Pose(positions * float(PIXELS_PER_METRE), np.array([b.angle for b in self.bodies]))

    def run(self, record_poses: bool = False) -> SimulationResult:
        """Simulate up to 1000 steps; solved when the goal holds for 180 consecutive steps."""
        step = self.world.Step
        holds = self.goal_holds
        streak = 0
        first_touch = None
        poses = []
        for n in range(1, MAX_STEPS + 1):
            step(TIME_STEP, VELOCITY_ITERATIONS, POSITION_ITERATIONS)
            if record_poses:
                poses.append(self.pose())
            if holds():
                streak += 1
                if first_touch is None:
                    first_touch = n
                if streak >= SUCCESS_STEPS:
                    return SimulationResult(True, n, first_touch, None, poses)
            else:
                streak = 0
            if n % SLEEP_CHECK_EVERY == 0 and self.all_asleep():
                # Frozen from here on: the streak grows by one per remaining step, or stays at zero.
                solved = streak > 0 and streak + (MAX_STEPS - n) >= SUCCESS_STEPS
                return SimulationResult(solved, n, first_touch, n, poses)
        return SimulationResult(False, MAX_STEPS, first_touch, None, poses)


def simulate(compiled: CompiledScene, ball: UserBall | None, record_poses: bool = False) -> SimulationResult:
    """Build the world and run it once."""
    return PhyreWorld(compiled, ball).run(record_poses)
