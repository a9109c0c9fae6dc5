"""The pool task sets: seeded 9-ball racks (the project's 100 games) and the reference formats (pooltool's racks
`racks_*.json` as `game-N`, single-shot layouts `single_shots_*.json` as `layout-N`), validated on the way in."""

from __future__ import annotations

import gzip
import json
import math
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from icprl_envs_pool.physics import default_physics

BALL_IDS = ("cue", "1", "2", "3", "4", "5", "6", "7", "8", "9")
RACK_JITTER = 5e-4  # of R: pooltool's rack leaves ~1e-3 R gaps between neighbours; ours the same order
GAMES_FILE = "data/games.json.gz"


class PoolTask(BaseModel):
    """One task: the balls on the table at the start (ids "cue", "1".."9" -> [x, y] in metres)."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    task_id: str
    balls: dict[str, tuple[float, float]]
    seed: int | None = None
    solution: list[str] = Field(default_factory=list)

    @field_validator("balls")
    @classmethod
    def _valid_balls(cls, balls: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        phys = default_physics()
        R, w, l = phys.ball.R, phys.table.w, phys.table.l
        if "cue" not in balls or not any(b != "cue" for b in balls):
            raise ValueError("a task needs the cue ball and at least one object ball")
        for bid, (x, y) in balls.items():
            if bid not in BALL_IDS:
                raise ValueError(f"unknown ball id {bid!r}")
            if not (R <= x <= w - R and R <= y <= l - R) or not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"ball {bid} at ({x}, {y}) is not on the playing area")
        ids = list(balls)
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                if math.dist(balls[a], balls[b]) < 2 * R * (1 - 1e-9):
                    raise ValueError(f"balls {a} and {b} overlap")
        return balls


def seeded_rack(seed: int) -> dict[str, tuple[float, float]]:
    """A 9-ball diamond (1 at the foot spot, 9 in the middle, 2-8 shuffled) with seeded jitter, and the cue ball at
    pooltool's start (0.85 w, 0.23 l). numpy's PCG64 makes it independent of Python's hash seed."""
    phys = default_physics()
    R, w, l = phys.ball.R, phys.table.w, phys.table.l
    rng = np.random.Generator(np.random.PCG64(seed))
    spacing = 2 * R * (1 + 2 * RACK_JITTER)
    rows = (1, 2, 3, 2, 1)
    spots = []
    for k, count in enumerate(rows):
        y = 0.75 * l + k * spacing * math.sqrt(3) / 2
        for c in range(count):
            spots.append((w / 2 + (c - (count - 1) / 2) * spacing, y))
    others = [str(n) for n in rng.permutation(np.arange(2, 9))]
    order = ["1", others[0], others[1], others[2], "9", others[3], others[4], others[5], others[6]]
    balls = {}
    for bid, (x, y) in zip(order, spots):
        r = RACK_JITTER * R * math.sqrt(rng.random())
        ang = 2 * math.pi * rng.random()
        balls[bid] = (x + r * math.cos(ang), y + r * math.sin(ang))
    balls["cue"] = (0.85 * w, 0.23 * l)
    return dict(sorted(balls.items(), key=lambda kv: BALL_IDS.index(kv[0])))


class TaskSet:
    """Tasks by id, and the splits' fixed orders."""

    def __init__(self, tasks: list[PoolTask], splits: dict[str, list[str]]):
        self.tasks = {t.task_id: t for t in tasks}
        self.splits = splits

    def ids(self, split: str) -> list[str]:
        if split not in self.splits:
            raise KeyError(f"unknown split {split!r}; this task set has {sorted(self.splits)}")
        return list(self.splits[split])


def _read_json(path: Path) -> dict:
    raw = path.read_bytes()
    if path.suffix == ".gz":
        raw = gzip.decompress(raw)
    data = json.loads(raw)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object")
    return data


def load_task_file(path: str | Path) -> TaskSet:
    """A reference racks file, a single-shots file, or a games file written by `build_tasks`."""
    path = Path(path)
    data = _read_json(path)
    if "layouts" in data:  # pooltool single shots: cue + ball "1"
        tasks = [PoolTask(task_id=f"layout-{int(x['layout'])}",
                          balls={"cue": x["cue_xy"], str(x.get("obj_id", "1")): x["obj_xy"]}) for x in data["layouts"]]
    elif "games" in data:
        tasks = [PoolTask(task_id=g.get("task_id", f"game-{int(g['game'])}"), balls=g["balls"], seed=g.get("seed"),
                          solution=g.get("solution", [])) for g in data["games"]]
    else:
        raise ValueError(f"{path}: neither a racks/games file nor a single-shots file")
    ids = [t.task_id for t in tasks]
    splits = {"test": ids, "all": ids}
    for name, members in (data.get("splits") or {}).items():
        splits[str(name)] = [str(m) for m in members]
    return TaskSet(tasks, splits)


@lru_cache(maxsize=1)
def default_tasks() -> TaskSet:
    """The project's 100 seeded games and their recorded solutions (`python -m icprl_envs_pool.build_tasks`)."""
    with resources.as_file(resources.files("icprl_envs_pool").joinpath(GAMES_FILE)) as path:
        return load_task_file(path)
