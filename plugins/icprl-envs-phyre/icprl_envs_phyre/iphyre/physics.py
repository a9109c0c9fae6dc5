"""The I-PHYRE simulator on pymunk 7 (<7.4), written from the constants of iphyre 0.2.3 (reference README).

Every detail below changes outcomes (the reference measured it): object insertion order (blocks, then balls, then
joints and springs), one `space.step(1/fps)` per frame with pymunk's default solver settings, the 66.67 moment of
every dynamic block, and DeepPHY's float clock that decides on which frame a timed click lands.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import pymunk
from pymunk._chipmunk_cffi import lib as _chipmunk


from icprl_envs_phyre.iphyre.game import Click, GameParams

SCREEN = 600.0  # px, origin top-left, y down
GRAVITY = (0.0, 100.0)  # px/s^2, down the screen
MAX_TIME = 15.0  # s per episode
SEGMENT_RADIUS = 10.0  # px: every block is a capsule this thick around its segment
ELASTICITY = 0.1
FRICTION = 0.5
MASS = 1.0
# iphyre computes a dynamic block's moment from a zero-length segment: 66.67 whatever the bar's length.
DYNAMIC_BLOCK_MOMENT = pymunk.moment_for_segment(MASS, (0, 0), (0, 0), SEGMENT_RADIUS)
SPRING_REST_LENGTH, SPRING_STIFFNESS, SPRING_DAMPING = 20.0, 1.0, 0.3
# pymunk's own C binding, for the two calls of the inner loop: `Body.position` builds a Vec2d per read and
# `Space.step` adds bookkeeping for callbacks and deferred adds/removals that this loop never uses; on these small
# scenes both cost as much as the physics itself. The version pin (<7.4) keeps this API.
_position = _chipmunk.cpBodyGetPosition


@dataclass(frozen=True)
class Pose:
    """Where everything is at one frame: per object (blocks, then balls) present flag, position and angle."""

    present: tuple[bool, ...]
    positions: tuple[tuple[float, float], ...]
    angles: tuple[float, ...]


@dataclass
class Rollout:
    """The outcome of running one timed plan for an episode."""

    solved: bool
    steps: int  # physics steps simulated (the solved step when solved)
    click_steps: list[int]  # per click, the frame (= steps already done) at which it was applied
    eliminated: list[bool]  # per click, whether it removed a block
    balls_out: int
    ball_out_steps: list[int | None]  # per ball, the first step after which it was below the screen
    fps: int
    final: Pose  # the world when the episode ended
    poses: list[Pose] = field(default_factory=list)  # one per step after the last click, when recorded

    @property
    def solved_time(self) -> float | None:
        return self.steps / self.fps if self.solved else None


class World:
    """One game's pymunk space. Objects are numbered as in the game: blocks first, then balls."""

    def __init__(self, params: GameParams) -> None:
        self.params = params
        self.space = pymunk.Space()
        self.space.gravity = GRAVITY
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Shape] = []
        self.present: list[bool] = []
        for i, (a, b) in enumerate(params.block):
            cx, cy = params.centre(i)
            if params.dynamic[i]:
                body = pymunk.Body(MASS, DYNAMIC_BLOCK_MOMENT)
            else:
                body = pymunk.Body(body_type=pymunk.Body.STATIC)
            body.position = (cx, cy)
            shape = pymunk.Segment(body, (a[0] - cx, a[1] - cy), (b[0] - cx, b[1] - cy), SEGMENT_RADIUS)
            self._add(body, shape)
        for x, y, r in params.ball:
            body = pymunk.Body(MASS, pymunk.moment_for_circle(MASS, 0, r))
            body.position = (x, y)
            self._add(body, pymunk.Circle(body, r))
        self.constraints: list[tuple[int, int, pymunk.Constraint]] = []
        for i, j in params.joint:
            self._constrain(i, j, pymunk.PinJoint(self.bodies[i], self.bodies[j]))
        for i, j in params.spring:
            spring = pymunk.DampedSpring(
                self.bodies[i], self.bodies[j], (0, 0), (0, 0), SPRING_REST_LENGTH, SPRING_STIFFNESS, SPRING_DAMPING
            )
            self._constrain(i, j, spring)
        self.ball_bodies = self.bodies[len(params.block) :]

    def __del__(self) -> None:
        """Empty the space before pymunk frees it: the cycle collector frees bodies and spaces in any order, and a body
        freed before the space that lists it corrupts Chipmunk's memory (a segfault in pymunk's `Body.freebody`)."""
        if "space" in self.__dict__:
            self.space.remove(*self.space.constraints, *self.space.shapes, *self.space.bodies)

    def _add(self, body: pymunk.Body, shape: pymunk.Shape) -> None:
        shape.elasticity = ELASTICITY
        shape.friction = FRICTION
        self.space.add(body, shape)
        self.bodies.append(body)
        self.shapes.append(shape)
        self.present.append(True)

    def _constrain(self, i: int, j: int, constraint: pymunk.Constraint) -> None:
        self.space.add(constraint)
        self.constraints.append((i, j, constraint))

    def click(self, x: float, y: float) -> int | None:
        """iphyre's click rule: remove the first present eliminable block under (x, y), with its constraints."""
        for i in range(len(self.params.block)):
            if not (self.present[i] and self.params.eli[i]):
                continue
            shape = self.shapes[i]
            (ax, ay), (bx, by) = shape.a, shape.b
            length = ((bx - ax) ** 2 + (by - ay) ** 2) ** 0.5
            ux, uy = (bx - ax) / length, (by - ay) / length
            px, py = self.bodies[i].position
            dx, dy = x - px, y - py
            if abs(dx * ux + dy * uy) < length / 2 and abs(dx * uy - dy * ux) < SEGMENT_RADIUS:
                self._remove(i)
                return i
        return None

    def eliminate(self, index: int) -> int | None:
        """Click the centre of eliminable block number `index` (the action's index)."""
        return self.click(*self.params.centre(self.params.eliminable_blocks[index]))

    def _remove(self, obj: int) -> None:
        kept = []
        for i, j, constraint in self.constraints:
            if obj in (i, j):
                self.space.remove(constraint)
            else:
                kept.append((i, j, constraint))
        self.constraints = kept
        self.space.remove(self.shapes[obj], self.bodies[obj])
        self.present[obj] = False

    def pose(self) -> Pose:
        return Pose(
            tuple(self.present),
            tuple((float(b.position.x), float(b.position.y)) for b in self.bodies),
            tuple(float(b.angle) for b in self.bodies),
        )


def initial_pose(params: GameParams) -> Pose:
    """Where everything starts."""
    world = World(params)
    return world.pose()


def click_frames(clicks: Sequence[Click], fps: int) -> list[int]:
    """The frame on which each click lands under DeepPHY's runner: a float clock that adds 1/fps per frame, a click
    due once `clock >= time`, at most one click per frame (a later one waits). Clicks must be sorted by time."""
    frames, clock, frame, pending = [], 0.0, 0, 0
    dt = 1 / fps
    while pending < len(clicks) and clock < MAX_TIME:
        if clock >= clicks[pending].time:
            frames.append(frame)
            pending += 1
        clock += dt
        frame += 1
    return frames


def run_plan(params: GameParams, clicks: Sequence[Click], fps: int, record_poses: bool = False) -> Rollout:
    """Play one episode: the clicks at their frames, one physics step per frame, until every ball is below the
    screen (solved) or the 15 s clock runs out. With `record_poses`, keep the pose after each step that follows the
    last click (the frames the keyframes are drawn from)."""
    world = World(params)
    frames = click_frames(clicks, fps)
    plan = dict(zip(frames, clicks))
    eliminated: list[bool] = []
    balls = [body._body for body in world.ball_bodies]
    out_steps: list[int | None] = [None] * len(balls)
    never_out = list(range(len(balls)))  # balls not yet seen below the screen
    poses: list[Pose] = []
    last_click = frames[-1] if frames else -1
    step_dt, clock, step, solved = 1 / fps, 0.0, 0, False
    space, space_step = world.space._space, _chipmunk.cpSpaceStep  # see _position
    while clock < MAX_TIME:
        click = plan.get(step)
        if click is not None:
            eliminated.append(world.eliminate(click.index) is not None)
        space_step(space, step_dt)
        step += 1
        if record_poses and step > last_click:
            poses.append(world.pose())
        for k in never_out[:]:
            if _position(balls[k]).y > SCREEN:
                out_steps[k] = step
                never_out.remove(k)
        # solved once every ball is below the screen at the same time (a spring may pull one back up)
        if not never_out and all(_position(ball).y > SCREEN for ball in balls):
            solved = True
            break
        clock += step_dt
    return Rollout(
        solved=solved,
        steps=step,
        click_steps=frames[: len(eliminated)],
        eliminated=eliminated,
        balls_out=sum(1 for ball in balls if _position(ball).y > SCREEN),
        ball_out_steps=out_steps,
        fps=fps,
        final=poses[-1] if poses else world.pose(),
        poses=poses,
    )
