"""The level format: a pydantic model of a Cut-the-Rope level, so that hand-written JSON files are validated on load.

Coordinates are screen pixels of the 320 × 480 portrait playfield, x to the right and y downwards (gravity points
to +y). A level file is one JSON object (or, for a task set, `{"levels": [...]}`):

    {"id": "box1-01", "box": 1,
     "candy": {"x": 160, "y": 150},
     "om_nom": {"x": 160, "y": 420},
     "pins": [{"x": 100, "y": 60}, {"x": 240, "y": 60, "length": 130}],
     "active_pins": [{"x": 160, "y": 300, "radius": 70}],
     "bubbles": [{"x": 160, "y": 260}],
     "air_cushions": [{"x": 40, "y": 260, "angle": 0}],
     "spikes": [{"x1": 200, "y1": 330, "x2": 300, "y2": 330}]}

`pins` hold a rope to the candy from the start; `length` defaults to the pin–candy distance (a taut rope) and may be
longer (a slack one), never shorter. `active_pins` grow a rope when the candy comes within `radius`. A bubble that
the candy touches carries it upward until popped. An air cushion blows along `angle` (degrees, 0 = +x, 90 = +y, i.e.
down the screen) when tapped. Spikes are segments that destroy the candy on contact. Om Nom's mouth is the goal.
Ids in actions are 1-based positions in these lists (Pin 1 is `pins[0]`).
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field, model_validator

WIDTH = 320
HEIGHT = 480
MARGIN = 400  # objects may sit a little outside the screen (pins above it), never far


def _coordinate() -> float:
    return Field(ge=-MARGIN, le=max(WIDTH, HEIGHT) + MARGIN)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Point(_Strict):
    x: float = _coordinate()
    y: float = _coordinate()


class Pin(Point):
    length: float | None = Field(default=None, gt=0, le=1000)


class ActivePin(Point):
    radius: float = Field(gt=10, le=300)


class AirCushion(Point):
    angle: float = Field(ge=-360, le=360)


class Spike(_Strict):
    x1: float = _coordinate()
    y1: float = _coordinate()
    x2: float = _coordinate()
    y2: float = _coordinate()


class Level(_Strict):
    """One level. Validation rejects ropes shorter than their span and levels with nothing to do."""

    id: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$")
    box: int = Field(default=1, ge=1, le=99)
    candy: Point
    om_nom: Point
    pins: list[Pin] = Field(default_factory=list, max_length=8)
    active_pins: list[ActivePin] = Field(default_factory=list, max_length=8)
    bubbles: list[Point] = Field(default_factory=list, max_length=8)
    air_cushions: list[AirCushion] = Field(default_factory=list, max_length=8)
    spikes: list[Spike] = Field(default_factory=list, max_length=32)

    @model_validator(mode="after")
    def _check(self) -> Level:
        for i, pin in enumerate(self.pins, 1):
            span = math.dist((pin.x, pin.y), (self.candy.x, self.candy.y))
            if pin.length is not None and pin.length < span - 1e-6:
                raise ValueError(f"Pin {i}: rope length {pin.length} is shorter than its span {span:.1f}")
        if not (self.pins or self.active_pins or self.bubbles or self.air_cushions):
            raise ValueError("a level needs at least one pin, active pin, bubble or air cushion")
        return self

    def rope_length(self, index: int) -> float:
        """The rope length of `pins[index]` (its span when the file leaves it out)."""
        pin = self.pins[index]
        span = math.dist((pin.x, pin.y), (self.candy.x, self.candy.y))
        return span if pin.length is None else pin.length


class Solution(_Strict):
    """A recorded action sequence (canonical action texts) that solves a level."""

    level_id: str
    actions: list[str]


class TaskSet(_Strict):
    """A task set file: the test split's levels, the train split's (`train_levels`, possibly none), and recorded
    solutions of either. Ids are unique across both, and every solution names one of them."""

    levels: list[Level]
    train_levels: list[Level] = Field(default_factory=list)
    solutions: list[Solution] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check(self) -> TaskSet:
        ids: set[str] = set()
        for level in (*self.levels, *self.train_levels):
            if level.id in ids:
                raise ValueError(f"two levels have the id {level.id!r}")
            ids.add(level.id)
        for solution in self.solutions:
            if solution.level_id not in ids:
                raise ValueError(f"a solution names the level {solution.level_id!r}, which the file does not hold")
        return self
