"""Build the project's 34 test levels (two sets, 21 + 13, as DeepPHY) and its train levels into `data/levels.json.gz`.
Deterministic and seeded:

    python -m icprl_envs_angrybirds.build_tasks [--candidates 60] [--cache build/angrybirds_candidates.jsonl]
    python -m icprl_envs_angrybirds.build_tasks --train-only    # the train levels again, the test levels kept

1. Candidate levels are drawn from seeds: one to three structures (pigs in the open, on platforms, in huts, on
   towers, behind walls, next to TNT) of wood, ice or stone, and a bird queue (set 1: red, yellow, blue; set 2: all
   five kinds). Every object is placed resting exactly on what carries it, so the level stands still when untouched.
2. Each candidate is played by DeepPHY's MOCK agent (angle ~ U(0, 90), power ~ U(0.5, 1)) `ROLLOUTS` times in the real
   simulator: the share of cleared rollouts estimates its MOCK success, and a clearing rollout is a solution.
   Results go to a JSON-lines cache keyed by seed, so an interrupted build resumes and shards can run in parallel.
3. Per set, levels are picked to follow a ladder of falling MOCK success (rising difficulty) whose mean is near the
   paper's MOCK 17.6 %. Levels no MOCK rollout cleared are given to the solver (`solver.solve`); a level the solver
   cannot clear, or that a no-op clears, is never picked. The chosen levels are ordered easy to hard.
4. The train split (DeepPHY's levels are evaluation only, so it has none of its own): the same families from other
   seeds (`TRAIN_SEED_BASE`), per set the first `TRAIN[set]` candidates that a no-op does not clear, that differ from
   every test level, and that the solver clears; each solution is confirmed by replay. Ids `train-1-01`, ...,
   interleaved over the sets like the test split.
"""

from __future__ import annotations

import argparse
import gzip
import itertools
import json
from pathlib import Path

import numpy as np

from icprl_core.tasks import read_json_file
from icprl_envs_angrybirds.codec import AngryBirdsCodec, Shot
from icprl_envs_angrybirds.levels import Level, LevelObject
from icprl_envs_angrybirds.objects import catalog
from icprl_envs_angrybirds.physics import World
from icprl_envs_angrybirds.solver import solve, solves
from icprl_envs_angrybirds.tasks import TASKS_FILE

SETS = {"1": 21, "2": 13}
BIRDS_BY_SET = {"1": ("BirdRed", "BirdRed", "BirdYellow", "BirdBlue"),
                "2": ("BirdRed", "BirdBlue", "BirdYellow", "BirdBlack", "BirdWhite")}
SLINGSHOT = (-6.0, -2.5)  # Science Birds' SLING_STANDARD_POS
ROLLOUTS = 40
TOP_SUCCESS = 0.6  # the easiest rung of the ladder
LADDER_POWER = 2.5  # rung i: TOP_SUCCESS·(1 − i/(n−1))^p, mean ≈ TOP_SUCCESS/(p+1) = 0.171
GAP = -0.002  # objects overlap their support by less than the collision slop: in contact from the first step, no drop
FIELD = (0.0, 7.6)  # x range of structure centres
MIN_SEPARATION = 1.9
SEED_BASE = {"1": 10_000, "2": 20_000}
SOLVER_CALLS = 2
TRAIN = {"1": 90, "2": 60}
TRAIN_SEED_BASE = {"1": 30_000, "2": 40_000}  # test candidates come from SEED_BASE on, far below


class Scene:
    """Objects placed on their supports: `put` returns the top of what it placed."""

    def __init__(self) -> None:
        self.objects: list[LevelObject] = []
        self.ground = catalog().ground_top

    def put(self, kind: str, type_: str, material: str | None, x: float, bottom: float, rotation: float = 0) -> float:
        cat = catalog()
        spec = {"Block": lambda: cat.blocks[type_], "Pig": lambda: cat.pigs[type_], "TNT": lambda: cat.tnt}[kind]()
        ys = [vx if rotation else vy for vx, vy in spec.vertices]
        y = bottom - min(ys) + GAP
        self.objects.append(LevelObject(kind=kind, type=type_, material=material, x=round(x, 4), y=round(y, 4),
                                        rotation=rotation))
        return y + max(ys)

    def platform(self, x: float, top: float, scale_x: float, scale_y: float = 0.5) -> float:
        height = catalog().platform_size * scale_y
        self.objects.append(LevelObject(kind="Platform", type="Platform", x=x, y=round(top - height / 2, 4),
                                        scale_x=scale_x, scale_y=scale_y))
        return top


def _pig_kind(rng: np.random.Generator) -> str:
    return str(rng.choice(["BasicSmall", "BasicSmall", "BasicMedium", "BasicBig"]))


def _material(rng: np.random.Generator) -> str:
    return str(rng.choice(["wood", "wood", "ice", "stone"]))


def open_pig(scene: Scene, x: float, rng: np.random.Generator) -> None:
    scene.put("Pig", _pig_kind(rng), None, x, scene.ground)


def platform_pig(scene: Scene, x: float, rng: np.random.Generator) -> None:
    top = scene.platform(x, scene.ground + float(rng.choice([1.0, 2.0, 3.0])), scale_x=2.0)
    scene.put("Pig", "BasicSmall", None, x, top)


def hut(scene: Scene, x: float, rng: np.random.Generator) -> None:
    material = _material(rng)
    top = scene.put("Block", "RectSmall", material, x - 0.55, scene.ground, rotation=90)
    scene.put("Block", "RectSmall", material, x + 0.55, scene.ground, rotation=90)
    roof = scene.put("Block", "RectMedium", material, x, top)
    scene.put("Pig", str(rng.choice(["BasicSmall", "BasicMedium"])), None, x, scene.ground)
    if rng.random() < 0.4:
        scene.put("Pig", "BasicSmall", None, x, roof)


def tower(scene: Scene, x: float, rng: np.random.Generator) -> None:
    material = _material(rng)
    top = scene.ground
    for _ in range(int(rng.integers(1, 4))):
        top = scene.put("Block", str(rng.choice(["SquareHole", "RectFat"])), material, x, top)
    scene.put("Pig", "BasicSmall", None, x, top)


def walled_pig(scene: Scene, x: float, rng: np.random.Generator) -> None:
    material = _material(rng)
    top = scene.ground
    for _ in range(int(rng.integers(1, 3))):
        top = scene.put("Block", "RectFat", material, x - 0.6, top, rotation=90)
    scene.put("Pig", _pig_kind(rng), None, x, scene.ground)


def tnt_pigs(scene: Scene, x: float, rng: np.random.Generator) -> None:
    scene.put("TNT", "TNT", None, x, scene.ground)
    scene.put("Pig", "BasicSmall", None, x + 0.75, scene.ground)
    if rng.random() < 0.5:
        scene.put("Pig", "BasicSmall", None, x - 0.75, scene.ground)


STRUCTURES = (open_pig, platform_pig, hut, tower, walled_pig, tnt_pigs)


def candidate(set_name: str, seed: int) -> Level:
    """A candidate level of a set, entirely determined by its seed."""
    rng = np.random.default_rng(seed)
    scene = Scene()
    count = int(rng.choice([1, 1, 2, 2, 3]))
    xs: list[float] = []
    while len(xs) < count:
        x = float(rng.uniform(*FIELD))
        if all(abs(x - other) >= MIN_SEPARATION for other in xs):
            xs.append(x)
    weights = np.array([3, 2, 3, 2, 2, 1 if set_name == "1" else 3], dtype=float)
    for x in sorted(xs):
        STRUCTURES[int(rng.choice(len(STRUCTURES), p=weights / weights.sum()))](scene, round(x, 2), rng)
    pigs = sum(1 for o in scene.objects if o.kind == "Pig")
    n_birds = int(np.clip(pigs + rng.integers(-1, 2), 1, 4))
    birds = tuple(str(rng.choice(BIRDS_BY_SET[set_name])) for _ in range(n_birds))
    return Level(id=f"cand-{seed}", birds=birds, slingshot=SLINGSHOT, objects=tuple(scene.objects))


def mock_rollouts(level: Level, seed: int, rollouts: int = ROLLOUTS) -> tuple[float, list[Shot] | None]:
    """(share of MOCK rollouts that clear the level, the first clearing shot sequence or None)."""
    codec = AngryBirdsCodec()
    rng = np.random.default_rng([seed, 7])
    wins, solution = 0, None
    for _ in range(rollouts):
        world = World(level)
        shots = []
        while world.birds_left and not world.solved:
            shot = codec.parse(codec.mock(rng, []))
            shots.append(shot)
            world.shoot(shot.angle, shot.power)
        if world.solved:
            wins += 1
            solution = solution or shots
    return wins / rollouts, solution


def noop_clears(level: Level) -> bool:
    world = World(level)
    while world.birds_left:
        world.idle()
    world.idle()
    return world.solved


def evaluate(set_name: str, seed: int) -> dict:
    level = candidate(set_name, seed)
    share, solution = mock_rollouts(level, seed)
    return {"set": set_name, "seed": seed, "mock": share, "noop": noop_clears(level),
            "solution": [s.model_dump() for s in solution] if solution else None}


def ladder(n: int) -> list[float]:
    return [TOP_SUCCESS * (1 - i / (n - 1)) ** LADDER_POWER for i in range(n)]


def pick(results: list[dict], n: int) -> list[dict]:
    """Greedy: for each rung, the closest unused candidate. The solver is tried on MOCK-unsolved ones when chosen, at
    most SOLVER_CALLS times per set (a failed search costs a minute); after that only solved candidates qualify."""
    pool = sorted((r for r in results if not r["noop"]), key=lambda r: r["seed"])
    chosen: list[dict] = []
    calls = 0
    for target in ladder(n):
        for r in sorted(pool, key=lambda r: (abs(r["mock"] - target), r["seed"])):
            if r in chosen or (r["solution"] is None and calls >= SOLVER_CALLS):
                continue
            if r["solution"] is None:
                calls += 1
                found = solve(candidate(r["set"], r["seed"]))
                if found is None:
                    pool.remove(r)
                    continue
                r["solution"] = [s.model_dump() for s in found]
            chosen.append(r)
            break
    return sorted(chosen, key=lambda r: (-r["mock"], r["seed"]))


def interleave(ids_by_set: dict[str, list[str]]) -> list[str]:
    """Round-robin over the sets, so the first N tasks cover both (SPEC §5)."""
    out, columns = [], list(ids_by_set.values())
    for i in range(max(len(c) for c in columns)):
        out.extend(c[i] for c in columns if i < len(c))
    return out


def build(candidates: int, cache: Path, out: Path) -> dict:
    cache.parent.mkdir(parents=True, exist_ok=True)
    done = {}
    if cache.exists():
        for line in cache.read_text().splitlines():
            record = json.loads(line)
            done[(record["set"], record["seed"])] = record
    with cache.open("a") as sink:
        for set_name in SETS:
            for i in range(candidates):
                key = (set_name, SEED_BASE[set_name] + i)
                if key not in done:
                    done[key] = evaluate(*key)
                    sink.write(json.dumps(done[key]) + "\n")
                    sink.flush()
    levels, solutions, estimate, ids_by_set = {}, {}, {}, {}
    for set_name, n in SETS.items():
        results = [done[(set_name, SEED_BASE[set_name] + i)] for i in range(candidates)]
        ids_by_set[set_name] = []
        for number, r in enumerate(pick(results, n), start=1):
            level_id = f"{set_name}-{number:02d}"
            level = candidate(set_name, r["seed"]).model_copy(update={"id": level_id})
            shots = [Shot(**s) for s in r["solution"]]
            if not solves(level, shots):
                raise RuntimeError(f"{level_id}: recorded solution does not replay")
            levels[level_id] = level.model_dump(mode="json")
            solutions[level_id] = [s.model_dump() for s in shots]
            estimate[level_id] = r["mock"]
            ids_by_set[set_name].append(level_id)
    splits = {"test": interleave(ids_by_set), **{f"set{k}": v for k, v in ids_by_set.items()}}
    data = with_train({"levels": levels, "splits": splits, "solutions": solutions, "mock_estimate": estimate})
    _write(out, data)
    return data


def with_train(data: dict) -> dict:
    """The task set with its train split generated anew (any earlier train levels replaced; the rest untouched)."""
    old = set(data["splits"].get("train", ()))
    parts = {key: {k: v for k, v in data[key].items() if k not in old}
             for key in ("levels", "solutions", "mock_estimate")}
    taken = {_content(Level.model_validate(level)) for level in parts["levels"].values()}
    ids_by_set: dict[str, list[str]] = {}
    for set_name, n in TRAIN.items():
        ids = ids_by_set[set_name] = []
        for seed in itertools.count(TRAIN_SEED_BASE[set_name]):
            if len(ids) == n:
                break
            level = candidate(set_name, seed)
            if _content(level) in taken or noop_clears(level):
                continue
            shots = solve(level)
            if shots is None:
                continue
            level_id = f"train-{set_name}-{len(ids) + 1:02d}"
            level = level.model_copy(update={"id": level_id})
            if not solves(level, shots):
                raise RuntimeError(f"{level_id}: the solver's solution does not replay")
            parts["levels"][level_id] = level.model_dump(mode="json")
            parts["solutions"][level_id] = [s.model_dump() for s in shots]
            parts["mock_estimate"][level_id] = mock_rollouts(level, seed)[0]
            ids.append(level_id)
    return {**parts, "splits": {**data["splits"], "train": interleave(ids_by_set)}}


def _content(level: Level) -> str:
    """A level's objects and birds, whatever its id: equal for the same level."""
    return json.dumps(level.model_dump(mode="json", exclude={"id"}), sort_keys=True)


def _write(out: Path, data: dict) -> None:
    out.write_bytes(gzip.compress(json.dumps(data, sort_keys=True).encode(), mtime=0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=60, help="candidate seeds per set")
    parser.add_argument("--cache", type=Path, default=Path("build/angrybirds_candidates.jsonl"))
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / TASKS_FILE)
    parser.add_argument("--train-only", action="store_true",
                        help="generate only the train levels into --out, keeping its test levels as they are")
    args = parser.parse_args()
    if args.train_only:
        data = with_train(read_json_file(args.out))
        _write(args.out, data)
    else:
        data = build(args.candidates, args.cache, args.out)
    for split in ("test", "train"):
        ids = data["splits"][split]
        mean = float(np.mean([data["mock_estimate"][level_id] for level_id in ids]))
        print(f"{split}: {len(ids)} levels, estimated MOCK success {mean:.3f}")
    print(f"wrote {len(data['levels'])} levels to {args.out}")
    for level_id in (*data["splits"]["test"], *data["splits"]["train"]):
        print(level_id, f"{data['mock_estimate'][level_id]:.3f}", len(data["levels"][level_id]["birds"]), "birds",
              len(data["solutions"][level_id]), "shots in the solution")


if __name__ == "__main__":
    main()
