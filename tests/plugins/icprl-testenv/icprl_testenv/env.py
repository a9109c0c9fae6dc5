"""Toss: throw a ball (angle, power) onto a target interval, or, in the multi-step modes, at a box to push it home.

Modes exercise the runner's three protocols: `single` (K attempts of one step, reset between), `steps` (one attempt
of up to 4 steps), `carry` (the state carries over; each step is an attempt).
"""

from __future__ import annotations

import math
import os
import re
import time

import numpy as np
from PIL import Image, ImageDraw

from icprl_core import Action, BenchmarkProtocol, InvalidAction, PhysicsEnv, PromptPieces, StepOutcome, json_object
from icprl_core.env import keyframe_indices
from icprl_core.tasks import TaskIndex

G = 9.81
ANGLES = (15, 30, 45, 60, 75)
POWERS = (1, 2, 3, 4, 5)
WORLD_W = 24.0
PX = 4  # pixels per metre
INSTRUCTIONS = "Answer `Angle: A, Power: P` with A in 15, 30, 45, 60, 75 and P in 1-5."
PROMPTS = PromptPieces(
    system="You throw a ball.",
    task="Land the ball on the red target.",
    action_format=INSTRUCTIONS,
    vla_template="$task\n$history\nAnswer with $action_format.",
    wm_template="$task\nAction: $action\nAnswer with JSON.",
)


class Toss(Action):
    angle: int
    power: int


def landing(angle: int, power: int) -> float:
    v = 4.0 + 2.0 * power
    return v * v * math.sin(math.radians(2 * angle)) / G


class TossCodec:
    instructions = INSTRUCTIONS
    epsilon = 1.0
    pattern = re.compile(r"angle\s*[:=]\s*(-?\d+)\s*,?\s*power\s*[:=]\s*(-?\d+)", re.I)

    def parse(self, text: str) -> Toss:
        text = text.strip()
        if text.startswith("{"):
            data = json_object(text, "with angle and power")
            angle, power = data.get("angle"), data.get("power")
        else:
            m = self.pattern.search(text)
            if not m:
                raise InvalidAction(f"expected 'Angle: A, Power: P', got {text[:40]!r}")
            angle, power = int(m.group(1)), int(m.group(2))
        if angle not in ANGLES:
            raise InvalidAction(f"angle {angle} is not one of {ANGLES}")
        if power not in POWERS:
            raise InvalidAction(f"power {power} is not in 1-5")
        return Toss(angle=angle, power=power)

    def format(self, action: Toss) -> str:
        return f"Angle: {action.angle}, Power: {action.power}"

    def actions(self) -> list[Toss]:
        return [Toss(angle=a, power=p) for a in ANGLES for p in POWERS]

    def sample(self, rng):
        return Toss(angle=int(rng.choice(ANGLES)), power=int(rng.choice(POWERS)))

    def neighbors(self, action, j, rng):
        out = []
        for da in (-15, 0, 15):
            for dp in (-1, 0, 1):
                a, p = action.angle + da, action.power + dp
                if (da or dp) and a in ANGLES and p in POWERS:
                    out.append(Toss(angle=a, power=p))
        if len(out) > j:
            out = [out[i] for i in sorted(rng.choice(len(out), j, replace=False))]
        return out

    def distance(self, a, b):
        return abs(a.angle - b.angle) / 15 + abs(a.power - b.power)

    def mock(self, rng, history):
        return self.format(self.sample(rng))


class TossEnv(PhysicsEnv):
    image_shape = (48, 96)
    codec = TossCodec()

    def __init__(
        self, mode: str = "single", tasks: int = 12, delay: float = 0.0, render_mode="rgb_array", record_keyframes=True
    ):
        if mode not in ("single", "steps", "carry"):
            raise ValueError(f"mode must be single, steps or carry, not {mode!r}")
        self.mode = mode
        self.delay = float(delay)  # seconds per step, so that tests can kill a run halfway
        self.protocol = BenchmarkProtocol(
            name="toss",
            max_attempts=4 if mode == "carry" else (5 if mode == "single" else 1),
            max_steps_per_attempt=4 if mode == "steps" else 1,
            resets_between_attempts=mode != "carry",
            default_strategy="perturbation",
            prompts=PROMPTS,
        )
        rng = np.random.default_rng(7)
        self._targets = [float(rng.uniform(4.0, 19.0)) for _ in range(tasks)]
        ids = [f"toss-{i:02d}" for i in range(len(self._targets))]
        self.tasks = TaskIndex("toss", {"test": ids[1::2], "train": ids[0::2], "all": ids})
        super().__init__(render_mode=render_mode, record_keyframes=record_keyframes)

    def _load(self, task_id):
        self.target = self._targets[int(task_id.split("-")[1])]
        self.box = self.target - 3.0
        self.last_landing = None
        self.trail: list[tuple[float, float]] = []

    def _apply(self, action):
        if os.environ.get("TOSS_EXPLODE") == self.task_id:  # lets a test make one episode fail, then recover
            raise RuntimeError("the toss machine jammed")
        if self.delay:
            time.sleep(self.delay)
        x = landing(action.angle, action.power)
        self.last_landing = x
        v = 4.0 + 2.0 * action.power
        vx, vy = v * math.cos(math.radians(action.angle)), v * math.sin(math.radians(action.angle))
        flight = 2 * vy / G
        self.trail = [(vx * t, vy * t - G * t * t / 2) for t in np.linspace(0, flight, 30)]
        events = [f"The ball landed at {x:.1f} m."]
        if self.mode == "single":
            solved = abs(x - self.target) <= 0.75
        else:
            if abs(x - self.box) <= 1.0:
                self.box += 1.5
                events.append(f"It pushed the box to {self.box:.1f} m.")
            solved = self.box >= self.target
        frames = []
        if self.record_keyframes:
            for i in keyframe_indices(len(self.trail)):
                frames.append(self._draw(upto=i + 1))
        return StepOutcome(solved=solved, progress=self._progress(), keyframes=frames, events=events,
                           info={"landing": round(x, 3)})

    def _progress(self):
        if self.mode == "single":
            return 1.0 if self.last_landing is not None and abs(self.last_landing - self.target) <= 0.75 else 0.0
        return float(np.clip(1 - (self.target - self.box) / 3.0, 0, 1))

    def _draw(self, upto=None):
        h, w = self.image_shape
        img = Image.new("RGB", (w, h), "white")
        d = ImageDraw.Draw(img)
        d.line([(0, h - 2), (w, h - 2)], fill="black")
        tx = self.target * PX
        d.rectangle([tx - 3, h - 5, tx + 3, h - 2], fill="red")
        if self.mode != "single":
            bx = self.box * PX
            d.rectangle([bx - 2, h - 8, bx + 2, h - 2], fill="brown")
        for px, py in self.trail[:upto]:
            d.point((px * PX, h - 2 - py * PX), fill="blue")
        return np.asarray(img, dtype=np.uint8).copy()

    def _render_raw(self):
        return self._draw()

    def _render_annotated(self, raw):
        img = Image.fromarray(raw)
        ImageDraw.Draw(img).text((2, 2), "T", fill="red")
        return np.asarray(img, dtype=np.uint8).copy()

    def _state_text(self):
        return f"Target at {self.target:.1f} m." + (f" Box at {self.box:.1f} m." if self.mode != "single" else "")
