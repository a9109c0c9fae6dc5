"""Build the project's own Kinetix level set: `python -m icprl_envs_kinetix.build_tasks [--out PATH]`.

Seeded and deterministic. Each template draws a level from its seed; a candidate is kept when doing nothing does not
solve it, the solver finds a solution that replay confirms, and its share of won random rollouts (the generator's
own, seeded apart from any benchmark) is at most `MAX_RANDOM_RATE`, so that no level is trivial. Levels are written
in Kinetix's own level format (`env_state`/`env_params`/`static_env_params`). Sizes follow Kinetix's: s has one
control and few shapes, m two controls, l more shapes and controls.
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from icprl_core.tasks import read_json_file

from icprl_envs_kinetix.codec import codec_for_level
from icprl_envs_kinetix.level import Level
from icprl_envs_kinetix.physics import EVENT_GOAL
from icprl_envs_kinetix.solver import beam_search, random_rollouts, replay
from icprl_envs_kinetix.tasks import OWN_DATA

SEED = 20260213
RANDOM_ROLLOUTS = 12
MAX_RANDOM_RATE = 0.5
PER_TEMPLATE = {"test": 12, "train": 15}
MAX_TRIES = 150  # candidates drawn per template and split before giving up on it
SEEDS_PER_SPLIT = 1000  # a template's split draws its candidates' seeds from a block of this many
FLOOR_TOP = 0.4
FIXED, DYNAMIC = True, False
NONE, GREEN, BLUE, RED = 0, 1, 2, 3


class LevelBuilder:
    """Assembles a level in Kinetix's format: floor, walls and ceiling first (as jax2d's empty scene), then shapes."""

    def __init__(self) -> None:
        self.polygons: list[dict] = []
        self.circles: list[dict] = []
        self.joints: list[dict] = []
        self.thrusters: list[dict] = []
        self.floor = self._box_at((2.5, -4.8), [(-2.5, 5.2), (2.5, 5.2), (2.5, -5.2), (-2.5, -5.2)], mode=2)
        self._box_at((0.0, 0.0), [(-5.0, 5.0), (0.0, 5.0), (0.0, 0.0), (-5.0, 0.0)], mode=2)
        self._box_at((0.0, 0.0), [(5.0, 5.0), (10.0, 5.0), (10.0, 0.0), (5.0, 0.0)], mode=2)
        self._box_at((2.5, 10.2), [(-2.5, 5.2), (2.5, 5.2), (2.5, -5.2), (-2.5, -5.2)], mode=2)

    def _box_at(self, position, vertices, mode=1, role=NONE, fixed=FIXED, rotation=0.0, density=1.0, friction=1.0):
        xs, ys = [v[0] for v in vertices], [v[1] for v in vertices]
        w, h = max(xs) - min(xs), max(ys) - min(ys)
        mass = w * h * density
        inertia = mass * (w * w + h * h) / 12.0
        self.polygons.append(
            {
                "position": list(position), "rotation": rotation, "velocity": [0.0, 0.0], "angular_velocity": 0.0,
                "inverse_mass": 0.0 if fixed else 1.0 / mass, "inverse_inertia": 0.0 if fixed else 1.0 / inertia,
                "friction": friction, "restitution": 0.0, "collision_mode": mode, "active": True,
                "n_vertices": len(vertices), "vertices": [list(v) for v in vertices], "radius": 0.0, "role": role,
                "density": density,
            }
        )
        return len(self.polygons) - 1

    def box(self, x, y, w, h, role=NONE, fixed=DYNAMIC, rotation=0.0, density=1.0, friction=1.0) -> int:
        """A rectangle centred at (x, y); returns its polygon index."""
        half = [(-w / 2, h / 2), (w / 2, h / 2), (w / 2, -h / 2), (-w / 2, -h / 2)]
        return self._box_at((x, y), half, role=role, fixed=fixed, rotation=rotation, density=density, friction=friction)

    def ball(self, x, y, r, role=NONE, fixed=DYNAMIC, density=1.0, friction=1.0) -> int:
        """A circle; returns its circle index (global index = polygons + index, resolved in `level`)."""
        mass = math.pi * r * r * density
        inertia = math.pi * r**4 / 4 * density  # jax2d's circle inertia
        self.circles.append(
            {
                "position": [x, y], "rotation": 0.0, "velocity": [0.0, 0.0], "angular_velocity": 0.0,
                "inverse_mass": 0.0 if fixed else 1.0 / mass, "inverse_inertia": 0.0 if fixed else 1.0 / inertia,
                "friction": friction, "restitution": 0.0, "collision_mode": 1, "active": True, "n_vertices": 0,
                "vertices": [], "radius": r, "role": role, "density": density,
            }
        )
        return -len(self.circles)  # circles are referenced by negative handles until the polygon count is final

    def joint(self, a, b, world_point, motor=None, binding=0, fixed=False, speed=1.0, power=1.0, limits=None):
        self.joints.append(
            {"a": a, "b": b, "point": world_point, "motor": motor is not None, "binding": binding, "fixed": fixed,
             "speed": speed, "power": power, "limits": limits}
        )

    def thruster(self, shape, rotation, power, binding=0, offset=(0.0, 0.0)):
        self.thrusters.append({"shape": shape, "rotation": rotation, "power": power, "binding": binding,
                               "offset": offset})

    def _global(self, handle: int) -> int:
        return handle if handle >= 0 else len(self.polygons) + (-handle - 1)

    def _shape(self, index: int) -> dict:
        return self.polygons[index] if index < len(self.polygons) else self.circles[index - len(self.polygons)]

    def level(self) -> Level:
        joints = []
        for j in self.joints:
            a, b = self._global(j["a"]), self._global(j["b"])
            sa, sb = self._shape(a), self._shape(b)

            def local(shape, point):
                dx, dy = point[0] - shape["position"][0], point[1] - shape["position"][1]
                c, s = math.cos(shape["rotation"]), math.sin(shape["rotation"])
                return [c * dx + s * dy, -s * dx + c * dy]

            lo, hi = j["limits"] or (0.0, 0.0)
            joints.append(
                {
                    "a_index": a, "b_index": b, "a_relative_pos": local(sa, j["point"]),
                    "b_relative_pos": local(sb, j["point"]), "active": True, "motor_speed": j["speed"],
                    "motor_power": j["power"], "motor_on": j["motor"], "motor_has_joint_limits": j["limits"] is not None,
                    "min_rotation": lo, "max_rotation": hi, "is_fixed_joint": j["fixed"],
                    "rotation": sb["rotation"] - sa["rotation"], "motor_binding": j["binding"],
                }
            )
        thrusters = [
            {
                "object_index": self._global(t["shape"]), "relative_position": list(t["offset"]),
                "rotation": t["rotation"], "power": t["power"], "active": True, "thruster_binding": t["binding"],
            }
            for t in self.thrusters
        ]
        return Level.model_validate(
            {
                "env_state": {
                    "polygon": self.polygons, "circle": self.circles, "joint": joints, "thruster": thrusters,
                    "gravity": [0.0, -9.81],
                },
                "env_params": {},
                "static_env_params": {},
            }
        )


def _mass_of(builder: LevelBuilder, handle: int) -> float:
    shape = builder._shape(builder._global(handle))
    return 1.0 / shape["inverse_mass"]


# ---- templates: each draws one level from a generator -------------------------------------------------------------
def thrust_hop(rng: np.random.Generator) -> Level:
    """s: a green block with one tilted thruster must land on a raised blue platform; red blocks flank the start."""
    b = LevelBuilder()
    side = rng.choice([-1.0, 1.0])
    x0 = 2.5 - side * rng.uniform(0.8, 1.8)
    size = rng.uniform(0.3, 0.45)
    green = b.box(x0, FLOOR_TOP + size / 2, size, size, role=GREEN)
    tilt = side * rng.uniform(0.25, 0.8)
    accel = rng.uniform(16.0, 28.0)
    b.thruster(green, math.pi / 2 - tilt, accel * _mass_of(b, green) / 10.0)
    gx = x0 + side * rng.uniform(1.3, 2.2)
    gy = rng.uniform(1.2, 2.6)
    b.box(gx, gy, rng.uniform(0.4, 0.8), 0.12, role=BLUE, fixed=FIXED)
    b.box(gx, gy + rng.uniform(0.7, 1.1), rng.uniform(0.8, 1.4), 0.12, role=RED, fixed=FIXED)
    return b.level()


def one_wheel(rng: np.random.Generator) -> Level:
    """s: a chassis on one motorised wheel; the blue goal is on one side, a red block on the other."""
    b = LevelBuilder()
    x0 = rng.uniform(1.8, 3.2)
    r = rng.uniform(0.15, 0.25)
    wheel = b.ball(x0, FLOOR_TOP + r, r, role=GREEN)
    chassis = b.box(x0, FLOOR_TOP + r + 0.1, rng.uniform(0.5, 0.9), 0.12)
    b.joint(chassis, wheel, (x0, FLOOR_TOP + r), motor=True, speed=rng.uniform(0.6, 1.2))
    side = rng.choice([-1.0, 1.0])
    gx = x0 + side * rng.uniform(1.0, 1.6)
    b.box(gx, FLOOR_TOP + 0.3, 0.2, 0.6, role=BLUE, fixed=FIXED)
    b.box(x0 - side * rng.uniform(0.7, 1.1), FLOOR_TOP + 0.25, 0.2, 0.5, role=RED, fixed=FIXED)
    if rng.random() < 0.5:  # a bump on the way
        b.box((x0 + gx) / 2, FLOOR_TOP + 0.04, rng.uniform(0.2, 0.5), 0.08, fixed=FIXED)
    return b.level()


def side_thrusters(rng: np.random.Generator) -> Level:
    """m: a green ball with a left and a right pusher must reach a blue ledge; red lines the floor under it."""
    b = LevelBuilder()
    x0 = rng.uniform(1.0, 4.0)
    r = rng.uniform(0.15, 0.22)
    green = b.ball(x0, FLOOR_TOP + r, r, role=GREEN)
    mass = _mass_of(b, green)
    up = rng.uniform(0.5, 1.0)
    b.thruster(green, math.pi / 2 - up, rng.uniform(14.0, 22.0) * mass / 10.0, binding=0)
    b.thruster(green, math.pi / 2 + up, rng.uniform(14.0, 22.0) * mass / 10.0, binding=1)
    gx = float(np.clip(x0 + rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 2.0), 0.5, 4.5))
    gy = rng.uniform(1.5, 3.2)
    b.box(gx, gy, rng.uniform(0.4, 0.7), 0.15, role=BLUE, fixed=FIXED)
    b.box(gx, FLOOR_TOP + 0.04, rng.uniform(0.8, 1.4), 0.08, role=RED, fixed=FIXED)
    b.box(rng.uniform(0.8, 4.2), rng.uniform(4.0, 4.7), rng.uniform(1.0, 2.0), 0.12, role=RED, fixed=FIXED)
    return b.level()


def two_wheel_car(rng: np.random.Generator) -> Level:
    """m: a green car with front and rear motors on separate bindings, a ramp, blue past the ramp, red behind."""
    b = LevelBuilder()
    x0 = rng.uniform(1.6, 3.4)
    side = rng.choice([-1.0, 1.0])
    r = rng.uniform(0.13, 0.2)
    width = rng.uniform(0.6, 0.9)
    chassis = b.box(x0, FLOOR_TOP + r + 0.12, width, 0.14, role=GREEN)
    for k, dx in enumerate((-width / 2 + r, width / 2 - r)):
        wheel = b.ball(x0 + dx, FLOOR_TOP + r, r)
        b.joint(chassis, wheel, (x0 + dx, FLOOR_TOP + r), motor=True, binding=k, speed=rng.uniform(0.7, 1.2))
    ramp_x = x0 + side * rng.uniform(0.9, 1.3)
    b.box(ramp_x, FLOOR_TOP, rng.uniform(0.6, 1.0), 0.25, fixed=FIXED, rotation=side * rng.uniform(0.1, 0.3))
    gx = float(np.clip(ramp_x + side * rng.uniform(0.7, 1.1), 0.3, 4.7))
    b.box(gx, FLOOR_TOP + 0.4, 0.15, 0.8, role=BLUE, fixed=FIXED)
    b.box(x0 - side * rng.uniform(0.8, 1.2), FLOOR_TOP + 0.3, 0.15, 0.6, role=RED, fixed=FIXED)
    return b.level()


def two_link_arm(rng: np.random.Generator) -> Level:
    """m: a two-link arm on a fixed base (shoulder M1, elbow M2) must put its green hand on a blue target."""
    b = LevelBuilder()
    bx = rng.uniform(1.5, 3.5)
    base_top = FLOOR_TOP + rng.uniform(0.6, 1.2)
    base = b.box(bx, (FLOOR_TOP + base_top) / 2, 0.2, base_top - FLOOR_TOP, fixed=FIXED)
    l1, l2 = rng.uniform(0.7, 1.1), rng.uniform(0.6, 0.9)
    link1 = b.box(bx, base_top + l1 / 2, 0.1, l1)
    link2 = b.box(bx, base_top + l1 + l2 / 2, 0.1, l2)
    hand = b.ball(bx, base_top + l1 + l2, 0.1, role=GREEN)
    b.joint(base, link1, (bx, base_top), motor=True, binding=0, speed=rng.uniform(0.3, 0.6), power=rng.uniform(1, 2))
    b.joint(link1, link2, (bx, base_top + l1), motor=True, binding=1, speed=rng.uniform(0.3, 0.6))
    b.joint(link2, hand, (bx, base_top + l1 + l2), fixed=True)
    angle = rng.uniform(0.6, 2.4) * rng.choice([-1.0, 1.0])
    reach = rng.uniform(0.5, 0.9) * (l1 + l2)
    tx = float(np.clip(bx + reach * math.sin(angle), 0.3, 4.7))
    ty = float(np.clip(base_top + reach * math.cos(angle), FLOOR_TOP + 0.2, 4.6))
    b.ball(tx, ty, 0.12, role=BLUE, fixed=FIXED)
    b.box(float(np.clip(bx - (tx - bx), 0.3, 4.7)), ty, 0.15, 0.15, role=RED, fixed=FIXED)
    return b.level()


def lander(rng: np.random.Generator) -> Level:
    """l: a green craft with a main engine (T1) and a side engine (T2) must land on a blue pad between red ground
    and gray obstacles."""
    b = LevelBuilder()
    b.polygons[0]["role"] = RED
    x0 = rng.uniform(0.8, 4.2)
    y0 = rng.uniform(2.5, 4.0)
    craft = b.box(x0, y0, 0.4, 0.25, role=GREEN)
    mass = _mass_of(b, craft)
    b.thruster(craft, math.pi / 2, rng.uniform(11.0, 16.0) * mass / 10.0, binding=0, offset=(0.0, -0.12))
    b.thruster(craft, rng.choice([0.0, math.pi]) + rng.uniform(-0.3, 0.3), rng.uniform(6.0, 10.0) * mass / 10.0,
               binding=1)
    pad_x = float(np.clip(x0 + rng.uniform(-2.0, 2.0), 0.5, 4.5))
    b.box(pad_x, FLOOR_TOP + 0.05, rng.uniform(0.5, 0.8), 0.1, role=BLUE, fixed=FIXED)
    for _ in range(int(rng.integers(2, 4))):
        ox = rng.uniform(0.3, 4.7)
        if abs(ox - pad_x) < 0.6 or abs(ox - x0) < 0.4:
            continue
        b.box(ox, rng.uniform(0.8, 3.0), rng.uniform(0.2, 0.6), rng.uniform(0.1, 0.4), fixed=FIXED)
    b.box(rng.uniform(0.5, 4.5), 4.7, rng.uniform(0.8, 1.6), 0.1, role=RED, fixed=FIXED)
    return b.level()


def catapult(rng: np.random.Generator) -> Level:
    """l: a motorised lever (M1) and a pusher wheel (M2) must fling a green ball onto a blue shelf over red ground
    and gray blocks."""
    b = LevelBuilder()
    side = rng.choice([-1.0, 1.0])
    px = 2.5 - side * rng.uniform(0.8, 1.6)
    pivot_y = FLOOR_TOP + 0.35
    post = b.box(px, (FLOOR_TOP + pivot_y) / 2, 0.12, pivot_y - FLOOR_TOP, fixed=FIXED)
    arm_len = rng.uniform(0.9, 1.3)
    lever = b.box(px, pivot_y, arm_len, 0.08)
    b.joint(post, lever, (px, pivot_y), motor=True, binding=0, speed=rng.uniform(1.5, 3.0), power=rng.uniform(2, 4),
            limits=(-0.8, 0.8))
    r = rng.uniform(0.1, 0.14)
    b.ball(px - side * (arm_len / 2 - r - 0.02), pivot_y + 0.04 + r, r, role=GREEN)
    wx = px - side * (arm_len / 2 + 0.35)
    wheel = b.ball(wx, FLOOR_TOP + 0.15, 0.15)
    hub = b.box(wx, FLOOR_TOP + 0.15, 0.1, 0.1, fixed=FIXED)
    b.joint(hub, wheel, (wx, FLOOR_TOP + 0.15), motor=True, binding=1, speed=rng.uniform(0.5, 1.0))
    gx = float(np.clip(px + side * rng.uniform(0.9, 1.6), 0.4, 4.6))
    gy = rng.uniform(0.7, 1.4)
    b.box(gx, gy, rng.uniform(0.4, 0.7), 0.12, role=BLUE, fixed=FIXED)
    b.box(gx - side * 0.4, FLOOR_TOP + 0.04, 0.5, 0.08, role=RED, fixed=FIXED)
    for _ in range(int(rng.integers(1, 3))):
        b.box(rng.uniform(0.4, 4.6), rng.uniform(2.6, 4.4), rng.uniform(0.3, 0.8), 0.12, fixed=FIXED)
    return b.level()


TEMPLATES: dict[str, tuple[str, Callable[[np.random.Generator], Level]]] = {
    "thrust_hop": ("s", thrust_hop),
    "one_wheel": ("s", one_wheel),
    "side_thrusters": ("m", side_thrusters),
    "two_wheel_car": ("m", two_wheel_car),
    "two_link_arm": ("m", two_link_arm),
    "lander": ("l", lander),
    "catapult": ("l", catapult),
}


def try_candidate(level: Level, seed: int) -> dict | None:
    """The level's record if it is kept (not solved by no-op, solved by the solver, not trivial), else None."""
    codec = codec_for_level(level)
    if replay(level, []).event == EVENT_GOAL:
        return None
    rng = np.random.default_rng([SEED, seed, 1])
    rollouts = []
    for _ in range(RANDOM_ROLLOUTS):
        rollouts += random_rollouts(level, codec, rng, 1)
        if sum(r.event == EVENT_GOAL for _, r in rollouts) > MAX_RANDOM_RATE * RANDOM_ROLLOUTS:
            return None  # too easy: stop early
    rate = sum(r.event == EVENT_GOAL for _, r in rollouts) / len(rollouts)
    wins = [seq for seq, r in rollouts if r.event == EVENT_GOAL]
    solution = min(wins, key=len) if wins else beam_search(level, codec, width=2)
    if solution is None:
        return None
    confirmed = replay(level, solution)
    if confirmed.event != EVENT_GOAL:
        return None
    return {
        "solution": [codec.vector(a) for a in solution],
        "solution_steps": confirmed.env_step,
        "random_success_rate": rate,
    }


def build(templates: list[str] | None = None, cache: Path | None = None, log: Callable[[str], None] = print) -> dict:
    """The whole task file (deterministic in SEED). `cache` (JSON lines of tried candidates) makes a run resumable, and
    runs over disjoint `templates` can share nothing but the cache format, so they parallelize."""
    tried = _read_cache(cache)
    tasks = [task for name in templates or list(TEMPLATES) for split in PER_TEMPLATE
             for task in template_tasks(name, split, tried, cache, log)]
    return _task_file(tasks)


def with_train(data: dict, cache: Path | None = None, log: Callable[[str], None] = print,
               per_template: int | None = None, max_tries: int = MAX_TRIES) -> dict:
    """The task file with its train tasks made afresh (`per_template` per template, from at most `max_tries`
    candidates each) and its test tasks as they are: the train candidates' seeds are apart from the test ones', and
    the first n train tasks of a template are the same whatever the count, so a larger train split only adds tasks.
    Tasks are in `build`'s order (per template, its test tasks, then its train ones), so with the defaults the file
    is the one a whole build writes."""
    if not 1 <= max_tries <= SEEDS_PER_SPLIT:
        raise ValueError(f"max_tries {max_tries}: at most {SEEDS_PER_SPLIT} (the seeds of a template's split)")
    per_template = PER_TEMPLATE["train"] if per_template is None else per_template
    tried = _read_cache(cache)
    test: dict[str, list[dict]] = {}
    for task in data["tasks"]:
        if task["split"] != "train":
            test.setdefault(task["template"], []).append(task)
    tasks = [task for name in TEMPLATES
             for task in (*test.get(name, []),
                          *template_tasks(name, "train", tried, cache, log, per_template, max_tries))]
    return _task_file(tasks, {**PER_TEMPLATE, "train": per_template}, max_tries)


def validation_set(data: dict, last: int, last_of: dict[str, int] | None = None) -> dict:
    """The task file with only the last `last` train tasks of each template (`last_of` names other counts) as its
    train split: of a larger generated split, tasks that a model trained on the shipped split, its first ones, never
    saw."""
    counts = {name: (last_of or {}).get(name, last) for name in TEMPLATES}
    unknown = sorted(set(last_of or {}) - set(TEMPLATES))
    if unknown or min(counts.values()) < 1:
        raise ValueError(f"--validation: {'unknown template ' + unknown[0] if unknown else 'at least 1 task each'}")
    train: dict[str, list[str]] = {}
    for task in data["tasks"]:
        if task["split"] == "train":
            train.setdefault(task["template"], []).append(task["task_id"])
    kept = {task_id for name, ids in train.items() for task_id in ids[-counts[name]:]}
    return {**data, "tasks": [t for t in data["tasks"] if t["split"] != "train" or t["task_id"] in kept]}


def template_tasks(name: str, split: str, tried: dict[str, dict | None], cache: Path | None,
                   log: Callable[[str], None], count: int | None = None, max_tries: int = MAX_TRIES) -> list[dict]:
    """The split's tasks of one template: the first `count` (PER_TEMPLATE[split]) candidates kept, drawn from seeds
    that depend on the template and the split alone (so runs over disjoint templates or splits parallelize)."""
    count = PER_TEMPLATE[split] if count is None else count
    t_index = list(TEMPLATES).index(name)  # seeds depend on the template, not on which ones this run builds
    s_index = list(PER_TEMPLATE).index(split)
    size, make = TEMPLATES[name]
    tasks = []
    for attempt in range(max_tries):
        if len(tasks) == count:
            break
        seed = (t_index * 10 + s_index) * SEEDS_PER_SPLIT + attempt
        level = make(np.random.default_rng([SEED, seed]))
        key = f"{name}:{seed}"
        if key not in tried:
            tried[key] = try_candidate(level, seed)
            if cache is not None:
                with cache.open("a") as handle:
                    handle.write(json.dumps({"key": key, "record": tried[key]}) + "\n")
        record = tried[key]
        if record is None or record["random_success_rate"] > MAX_RANDOM_RATE:  # a cache from a looser run
            continue
        task_id = f"{size}/{name}_{'' if split == 'test' else 'train_'}{len(tasks) + 1:02d}"
        tasks.append({"task_id": task_id, "template": name, "seed": seed, "split": split,
                      "level": level.model_dump(mode="json"), **record})
        log(f"{task_id}: seed {seed}, random {record['random_success_rate']:.2f}, "
            f"solution {len(record['solution'])} decisions")
    log(f"{name} {split}: kept {len(tasks)}/{count}")
    return tasks


def _read_cache(cache: Path | None) -> dict[str, dict | None]:
    tried: dict[str, dict | None] = {}
    if cache is not None and cache.exists():
        for line in cache.read_text().splitlines():
            entry = json.loads(line)
            tried[entry["key"]] = entry["record"]
    return tried


def _task_file(tasks: list[dict], per_template: dict[str, int] = PER_TEMPLATE, max_tries: int = MAX_TRIES) -> dict:
    generator = {"module": __name__, "seed": SEED, "random_rollouts": RANDOM_ROLLOUTS,
                 "max_random_rate": MAX_RANDOM_RATE, "per_template": per_template}
    if max_tries != MAX_TRIES:  # the shipped file's generator record names only the defaults
        generator["max_tries"] = max_tries
    return {"generator": generator, "tasks": tasks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "data" / OWN_DATA)
    parser.add_argument("--template", action="append", help="only these templates (for a quick look)")
    parser.add_argument("--cache", type=Path, help="JSON-lines cache of tried candidates: resume where a run stopped")
    parser.add_argument("--train-only", action="store_true",
                        help="make only the train tasks, into the --out file, keeping its test tasks as they are")
    parser.add_argument("--train-per-template", type=int, default=PER_TEMPLATE["train"],
                        help="with --train-only: train tasks per template (a larger count only adds tasks)")
    parser.add_argument("--max-tries", type=int, default=MAX_TRIES,
                        help=f"with --train-only: candidates drawn per template (at most {SEEDS_PER_SPLIT})")
    parser.add_argument("--validation", action="append", metavar="N|TEMPLATE=N",
                        help="write to --out the --from file with only its last N train tasks per template "
                             "(TEMPLATE=N: another count for one template; repeatable)")
    parser.add_argument("--from", dest="source", type=Path, help="with --validation: the task file to take them from")
    args = parser.parse_args()
    if args.validation:
        if args.source is None:
            parser.error("--validation needs --from FILE")
        counts = {name: count for name, _, count in (spec.rpartition("=") for spec in args.validation)}
        try:
            data = validation_set(read_json_file(args.source), int(counts.pop("", 0)),
                                  {name: int(count) for name, count in counts.items()})
        except ValueError as exc:  # a count that is no integer, an unknown template, a count below 1
            parser.error(str(exc))
    elif args.train_only:
        data = with_train(read_json_file(args.out), args.cache, per_template=args.train_per_template,
                          max_tries=args.max_tries)
    else:
        data = build(args.template, args.cache)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(gzip.compress(json.dumps(data, separators=(",", ":")).encode(), mtime=0))
    print(f"wrote {len(data['tasks'])} tasks to {args.out}")


if __name__ == "__main__":
    main()
