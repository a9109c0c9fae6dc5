"""The Cut-the-Rope world on pymunk: a candy hung on ropes, with active pins, bubbles, air cushions, spikes and Om Nom.

The original game models a rope as point masses under "no longer than" distance constraints (Verlet). Here a rope is
a chain of light point masses linked by pymunk slide joints (min 0, max one segment), stepped with several substeps per
frame; a chain of pivot joints would stretch badly under the candy's weight. A rope is also never longer end to end
than its length, so one more slide joint ties the pin to the candy directly: it is slack whenever the chain is, and
takes the candy's load when the chain pulls taut, which keeps the stretch far below the 5 % a player would notice.
Everything else is geometry checked once per frame: nothing in the game collides with anything.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import pymunk

from icprl_envs_cutrope.levels import HEIGHT, WIDTH, Level

FPS = 60  # frames per simulated second (observations and checks)
SUBSTEPS = 6  # physics steps per frame: what keeps a chain of slide joints inextensible
DT = 1.0 / (FPS * SUBSTEPS)
ITERATIONS = 10  # pymunk solver iterations per step
JOINT_ERROR_BIAS = 0.1**60  # a rope corrects 90 % of its overstretch every 1/60 s (pymunk's default: 10 %)
GRAVITY = 900.0  # px/s², downwards

CANDY_RADIUS = 14.0
CANDY_MASS = 1.0
SEGMENT = 24.0  # px per rope segment (the end-to-end joint bears the load, the chain gives the shape)
PARTICLE_MASS = 0.03  # a rope weighs little next to the candy, as in the game
AIR_DAMPING = 0.8  # share of velocity kept per simulated second (air drag), for candy and rope alike

MOUTH_RADIUS = 22.0  # the candy is eaten when its centre comes this close to Om Nom's mouth
BUBBLE_RADIUS = 26.0
BUBBLE_RISE = 90.0  # px/s: a bubble's terminal upward speed
BUBBLE_DRAG = 4.0  # 1/s: how fast a bubble reaches it
CUSHION_RANGE = 180.0  # px an air cushion reaches
CUSHION_CONE = math.radians(35.0)  # half-angle of its jet
CUSHION_IMPULSE = 260.0  # px/s of candy velocity per tap, at the nozzle; falls off linearly to 0 at the range
TAP_INTERVAL = 0.1  # s between the taps of one action
SPIKE_HALF_WIDTH = 6.0
LOST_MARGIN = 40.0  # the candy is lost once it is this far outside the screen


@dataclass
class Rope:
    """One rope: the anchor, its particles in order from the anchor to the candy, and its constraints."""

    anchor: tuple[float, float]
    length: float
    particles: list[pymunk.Body]
    constraints: list[pymunk.Constraint]

    def points(self, candy: tuple[float, float]) -> list[tuple[float, float]]:
        """The polyline from the anchor through the particles to the candy."""
        return [self.anchor, *[tuple(p.position) for p in self.particles], candy]

    def stretch(self, candy: tuple[float, float]) -> float:
        """Path length over rope length, minus 1 (0 when slack or exactly taut)."""
        pts = self.points(candy)
        path = sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))
        return max(0.0, path / self.length - 1.0)


@dataclass
class WorldState:
    """What has happened to the level's objects. Indices are 0-based positions in the level's lists."""

    time: float = 0.0
    status: str = "running"  # running | eaten | lost
    cause: str = ""
    pins_cut: set[int] = field(default_factory=set)
    active_attached: set[int] = field(default_factory=set)
    active_cut: set[int] = field(default_factory=set)
    bubbles_popped: set[int] = field(default_factory=set)
    bubble_holding: int | None = None
    taps: list[tuple[float, int]] = field(default_factory=list)  # (time due, cushion) taps still to come
    closest: float = float("inf")  # the smallest candy–mouth distance so far


class CutRopeWorld:
    """A level's world in motion. Actions change it at once; `run(seconds)` advances it frame by frame."""

    def __init__(self, level: Level) -> None:
        self.level = level
        self.space = pymunk.Space()
        self.space.gravity = (0.0, GRAVITY)
        self.space.iterations = ITERATIONS
        self.space.damping = AIR_DAMPING
        self.candy = pymunk.Body(CANDY_MASS, float("inf"))
        self.candy.position = (level.candy.x, level.candy.y)
        self.space.add(self.candy)
        self.state = WorldState()
        self.pin_ropes: dict[int, Rope] = {}
        self.active_ropes: dict[int, Rope] = {}
        self.events: list[str] = []
        self.start_distance = self.mouth_distance()
        for i, pin in enumerate(level.pins):
            self.pin_ropes[i] = self._make_rope((pin.x, pin.y), level.rope_length(i))
        self._check_frame()

    def __del__(self) -> None:
        """Empty the space before pymunk frees it: the cycle collector frees bodies and spaces in any order, and a body
        freed before the space that lists it corrupts Chipmunk's memory (a segfault in pymunk's `Body.freebody`)."""
        if "space" in self.__dict__:
            self.space.remove(*self.space.constraints, *self.space.shapes, *self.space.bodies)

    # ---- construction --------------------------------------------------------------------------------------------
    def _make_rope(self, anchor: tuple[float, float], length: float) -> Rope:
        """A chain from `anchor` to the candy, its particles laid on the straight line (they sag if it is slack)."""
        n = max(2, math.ceil(length / SEGMENT))
        segment = length / n
        ax, ay = anchor
        cx, cy = self.candy.position
        particles, constraints = [], []
        previous, previous_is_anchor = self.space.static_body, True
        for k in range(1, n):
            body = pymunk.Body(PARTICLE_MASS, float("inf"))
            body.position = (ax + (cx - ax) * k / n, ay + (cy - ay) * k / n)
            body.velocity = self.candy.velocity * (k / n)
            anchor_a = anchor if previous_is_anchor else (0.0, 0.0)
            constraints.append(pymunk.SlideJoint(previous, body, anchor_a, (0.0, 0.0), 0.0, segment))
            particles.append(body)
            previous, previous_is_anchor = body, False
        constraints.append(pymunk.SlideJoint(previous, self.candy, (0.0, 0.0), (0.0, 0.0), 0.0, segment))
        constraints.append(pymunk.SlideJoint(self.space.static_body, self.candy, anchor, (0.0, 0.0), 0.0, length))
        for joint in constraints:
            joint.error_bias = JOINT_ERROR_BIAS
        self.space.add(*particles, *constraints)
        return Rope(anchor, length, particles, constraints)

    def _remove_rope(self, rope: Rope) -> None:
        self.space.remove(*rope.constraints, *rope.particles)

    # ---- actions (the caller has checked that the object is there to act on) -------------------------------------------------
    def cut_pin(self, index: int) -> None:
        rope = self.pin_ropes.pop(index)
        self._remove_rope(rope)
        self.state.pins_cut.add(index)
        self.events.append(f"The rope of Pin {index + 1} was cut.")

    def cut_active_pin(self, index: int) -> None:
        rope = self.active_ropes.pop(index)
        self._remove_rope(rope)
        self.state.active_cut.add(index)
        self.events.append(f"The rope of Active Pin {index + 1} was cut.")

    def pop_bubble(self, index: int) -> None:
        self.state.bubbles_popped.add(index)
        if self.state.bubble_holding == index:
            self.state.bubble_holding = None
            self.events.append(f"Bubble {index + 1} was popped and released the candy.")
        else:
            self.events.append(f"Bubble {index + 1} was popped while empty.")

    def tap_air_cushion(self, index: int, times: int) -> None:
        """Queue `times` taps, TAP_INTERVAL apart, starting now."""
        for k in range(times):
            self.state.taps.append((self.state.time + k * TAP_INTERVAL, index))
        self.events.append(f"Air Cushion {index + 1} was tapped {times} time{'s' if times > 1 else ''}.")

    # ---- queries -------------------------------------------------------------------------------------------------
    def candy_position(self) -> tuple[float, float]:
        return tuple(self.candy.position)

    def mouth_distance(self) -> float:
        return math.dist(self.candy.position, (self.level.om_nom.x, self.level.om_nom.y))

    def progress(self) -> float:
        """1 − candy–mouth distance / initial distance, clipped to 0..1 (1 once eaten)."""
        if self.state.status == "eaten":
            return 1.0
        if self.start_distance <= 0:
            return 0.0
        return min(1.0, max(0.0, 1.0 - self.mouth_distance() / self.start_distance))

    def closest_progress(self) -> float:
        """`progress` at the closest approach so far (how near the candy has come to Om Nom)."""
        if self.start_distance <= 0:
            return 0.0
        return min(1.0, max(0.0, 1.0 - self.state.closest / self.start_distance))

    def present_bubbles(self) -> list[int]:
        return [i for i in range(len(self.level.bubbles)) if i not in self.state.bubbles_popped]

    def bubble_position(self, index: int) -> tuple[float, float]:
        if self.state.bubble_holding == index:
            return self.candy_position()
        b = self.level.bubbles[index]
        return (b.x, b.y)

    def max_stretch(self) -> float:
        """The largest stretch of any rope now (0 when there is none)."""
        candy = self.candy_position()
        ropes = [*self.pin_ropes.values(), *self.active_ropes.values()]
        return max((r.stretch(candy) for r in ropes), default=0.0)

    # ---- time ----------------------------------------------------------------------------------------------------
    def run(self, seconds: float, on_frame: Callable[[int], None] | None = None) -> int:
        """Advance up to `seconds` (whole frames), stopping early once the candy is eaten or lost. Returns frames run."""
        frames = max(1, round(seconds * FPS))
        for frame in range(frames):
            if self.state.status != "running":
                return frame
            self._fire_taps()
            for _ in range(SUBSTEPS):
                if self.state.bubble_holding is not None:
                    self._bubble_lift()
                self.space.step(DT)
            self.state.time = round(self.state.time + 1.0 / FPS, 9)
            self._check_frame()
            if on_frame is not None:
                on_frame(frame)
        return frames

    def _bubble_lift(self) -> None:
        """Inside a bubble: buoyancy that cancels gravity and a drag that drives the candy to the bubble's rise speed."""
        vx, vy = self.candy.velocity
        fx = -CANDY_MASS * BUBBLE_DRAG * vx
        fy = -CANDY_MASS * GRAVITY + CANDY_MASS * BUBBLE_DRAG * (-BUBBLE_RISE - vy)
        self.candy.apply_force_at_world_point((fx, fy), self.candy.position)

    def _fire_taps(self) -> None:
        due = [t for t in self.state.taps if t[0] <= self.state.time + 1e-9]
        if not due:
            return
        self.state.taps = [t for t in self.state.taps if t[0] > self.state.time + 1e-9]
        for _, index in due:
            cushion = self.level.air_cushions[index]
            dx, dy = self.candy.position.x - cushion.x, self.candy.position.y - cushion.y
            distance = math.hypot(dx, dy)
            direction = math.radians(cushion.angle)
            off_axis = abs(_wrap(math.atan2(dy, dx) - direction)) if distance > 1e-9 else 0.0
            if distance > CUSHION_RANGE or off_axis > CUSHION_CONE:
                continue
            dv = CUSHION_IMPULSE * (1.0 - distance / CUSHION_RANGE)
            self.candy.apply_impulse_at_world_point(
                (CANDY_MASS * dv * math.cos(direction), CANDY_MASS * dv * math.sin(direction)), self.candy.position
            )

    def _check_frame(self) -> None:
        """The once-per-frame rules: Om Nom eats, spikes and the screen edge lose, bubbles catch, active pins grab."""
        x, y = self.candy.position
        distance = self.mouth_distance()
        self.state.closest = min(self.state.closest, distance)
        if distance <= MOUTH_RADIUS:
            self._end("eaten", "Om Nom ate the candy.")
            return
        for spike in self.level.spikes:
            if _segment_distance((x, y), (spike.x1, spike.y1), (spike.x2, spike.y2)) <= CANDY_RADIUS + SPIKE_HALF_WIDTH:
                self._end("lost", "The candy hit spikes and broke.")
                return
        if not (-LOST_MARGIN <= x <= WIDTH + LOST_MARGIN and -LOST_MARGIN <= y <= HEIGHT + LOST_MARGIN):
            self._end("lost", "The candy left the screen.")
            return
        if self.state.bubble_holding is None:
            for i in self.present_bubbles():
                b = self.level.bubbles[i]
                if math.dist((x, y), (b.x, b.y)) <= BUBBLE_RADIUS:
                    self.state.bubble_holding = i
                    self.events.append(f"Bubble {i + 1} caught the candy and lifts it.")
                    break
        for i, pin in enumerate(self.level.active_pins):
            if i in self.state.active_attached:
                continue
            distance = math.dist((x, y), (pin.x, pin.y))
            if distance <= pin.radius:
                self.state.active_attached.add(i)
                self.active_ropes[i] = self._make_rope((pin.x, pin.y), max(distance, SEGMENT))
                self.events.append(f"Active Pin {i + 1} grew a rope to the candy.")

    def _end(self, status: str, sentence: str) -> None:
        self.state.status = status
        self.state.cause = sentence
        self.events.append(sentence)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _segment_distance(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)
