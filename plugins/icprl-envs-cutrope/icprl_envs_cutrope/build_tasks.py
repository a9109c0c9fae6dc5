"""Builds the shipped task set: 88 test levels in five boxes of rising difficulty and the generated train levels,
each with a recorded solution.

    nice -n 15 python -m icprl_envs_cutrope.build_tasks [--cache FILE] [--seeds A:B]   # the test set, then train
    nice -n 15 python -m icprl_envs_cutrope.build_tasks --train-only   # only the train levels, into the existing file

Deterministic and seeded: candidate k of family f is built from `numpy.random.default_rng([SEED, f, k])` alone, so
the candidates can be made in any order, in parallel (`--seeds`), and resumed from the cache (one JSON line each).
A family is a set of mechanics, as the game's boxes bring them in: 1 pins, 2 bubbles, 3 active pins, 4 air cushions,
5 all of them together. A candidate is made constructively: a random layout, a random play of it, and Om Nom put where
that play takes the candy after its last action. It is kept when waiting alone never feeds Om Nom and DeepPHY's MOCK
agent solves it at most MAX_MOCK of the time. Each kept candidate's difficulty is then measured: its MOCK success rate
on RATE_ROLLOUTS fresh rollouts. `tiered_choice` takes, per box, the solver-verified candidates nearest that box's
target rate (BOX_TARGETS: falling from box 1 to box 5, their mean near the paper's 11.36 %) and deals the 88, ranked
by that rate, into the boxes. Every budget is a count, never a time, so the result does not depend on the machine.

The train split (`train_levels`) is made by the same generator on other seeds (TRAIN_SEED): per family the first
TRAIN_PER_FAMILY kept candidates the solver solves, with no tiering by MOCK rate, so that training never sees a test
level. `--train-only` makes only these (half a minute, against the test set's 17.6) and replaces the file's train levels.
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from icprl_core.protocols import InvalidAction

from icprl_envs_cutrope.codec import SLEEP_CHOICES, CutRopeAction
from icprl_envs_cutrope.levels import HEIGHT, WIDTH, Level, Solution, TaskSet
from icprl_envs_cutrope.physics import CutRopeWorld
from icprl_envs_cutrope.play import MAX_STEPS, step_world
from icprl_envs_cutrope.solver import codec_for, replay, solve
from icprl_envs_cutrope.tasks import TASK_FILE, read_task_set

SEED = 20260
TRAIN_SEED = SEED + 1  # the train levels' candidates: other seeds than any test level's
TRAIN_PER_FAMILY = 40  # 200 train levels
FAMILIES = (1, 2, 3, 4, 5)  # the layouts' mechanics: pins, bubbles, active pins, air cushions, all together
BOX_SIZES = {1: 18, 2: 18, 3: 18, 4: 17, 5: 17}  # 88 levels, as DeepPHY played
# The MOCK success rate each box aims at: rising difficulty, weighted mean 11.2 % (the paper's 11.36 %), the steps
# wide enough that 3 runs (54 episodes a box, about ±5 points) mostly keep the boxes in order.
BOX_TARGETS = {1: 0.30, 2: 0.15, 3: 0.07, 4: 0.03, 5: 0.0}
TARGET_MOCK = 0.1136  # the paper's MOCK success rate on Cut the Rope
SPIKES = {1: 1, 2: 2, 3: 1, 4: 1, 5: 3}  # spike bars tried per family (in 70 % of the candidates)
POOL = 108  # candidates kept per family, to choose from
MOCK_ROLLOUTS = 24  # the cheap estimate that turns away candidates too easy to keep
RATE_ROLLOUTS = 96  # the measured MOCK rate of a kept candidate, on seeds RATE_SEED + k (independent of the above)
RATE_SEED = 1_000_000
MAX_MOCK = 0.6  # candidates MOCK solves more often than this are too easy to keep
WAIT = CutRopeAction(name="sleep", seconds=5.0)  # ten of these is the longest an agent can wait
PLAN_SLEEP_SHARE = 0.4
SPIKE_CLEARANCE = 40.0  # px between a spike and the solution's path
OM_NOM_CLEARANCE = 60.0  # px between Om Nom's mouth and any pin, active pin, bubble or air cushion (none hides him)
DEFAULT_CACHE = Path("build/cutrope_candidates.jsonl")  # resumable, beside the other builds (git-ignored)


# ---- layouts ---------------------------------------------------------------------------------------------------------
def _pin_around(rng, candy, length_factor=(1.0, 1.25)) -> dict:
    x = float(rng.uniform(20, WIDTH - 20))
    y = float(rng.uniform(15, 130))
    span = math.dist((x, y), candy)
    return {"x": round(x), "y": round(y), "length": round(span * float(rng.uniform(*length_factor)) + 1)}


def layout(family: int, rng: np.random.Generator) -> dict:
    """A random layout of family `family` (no Om Nom and no spikes yet)."""
    candy = (float(rng.uniform(90, WIDTH - 90)), float(rng.uniform(110, 230)))
    data: dict = {"candy": {"x": round(candy[0]), "y": round(candy[1])}}
    candy = (data["candy"]["x"], data["candy"]["y"])
    if family == 1:
        data["pins"] = [_pin_around(rng, candy) for _ in range(int(rng.integers(2, 4)))]
    elif family == 2:
        data["pins"] = [_pin_around(rng, candy) for _ in range(int(rng.integers(1, 3)))]
        data["bubbles"] = [{"x": round(candy[0] + rng.uniform(-70, 70)), "y": round(candy[1] + rng.uniform(60, 200))}]
    elif family == 3:
        data["pins"] = [_pin_around(rng, candy) for _ in range(int(rng.integers(1, 3)))]
        data["active_pins"] = [
            {"x": round(rng.uniform(40, WIDTH - 40)), "y": round(candy[1] + rng.uniform(40, 200)),
             "radius": round(rng.uniform(50, 90))}
            for _ in range(int(rng.integers(1, 3)))
        ]
    elif family == 4:
        data["pins"] = [_pin_around(rng, candy)]
        bubble = (candy[0] + rng.uniform(-40, 40), candy[1] + rng.uniform(60, 160))
        data["bubbles"] = [{"x": round(bubble[0]), "y": round(bubble[1])}]
        sides = rng.permutation([0, 1])[: int(rng.integers(1, 3))]
        data["air_cushions"] = [
            {"x": 22 if side == 0 else WIDTH - 22, "y": round(bubble[1] - rng.uniform(-20, 120)),
             "angle": 0 if side == 0 else 180}
            for side in sides
        ]
    else:
        data["pins"] = [_pin_around(rng, candy) for _ in range(2)]
        data["active_pins"] = [
            {"x": round(rng.uniform(40, WIDTH - 40)), "y": round(candy[1] + rng.uniform(60, 200)),
             "radius": round(rng.uniform(50, 80))}
        ]
        bubble = (candy[0] + rng.uniform(-60, 60), candy[1] + rng.uniform(80, 200))
        data["bubbles"] = [{"x": round(bubble[0]), "y": round(bubble[1])}]
        side = int(rng.integers(2))
        data["air_cushions"] = [
            {"x": 22 if side == 0 else WIDTH - 22, "y": round(bubble[1] - rng.uniform(0, 120)),
             "angle": 0 if side == 0 else 180}
        ]
    return data


# ---- a candidate -----------------------------------------------------------------------------------------------------
def random_play(level: Level, rng: np.random.Generator, actions_wanted: int) -> tuple[list, list]:
    """A random play (object actions with random sleeps between): its actions and, per frame, (step, x, y, vy)."""
    world = CutRopeWorld(level)
    plan: list[CutRopeAction] = []
    path: list[tuple[int, float, float, float]] = []
    done = 0
    while len(plan) < MAX_STEPS and world.state.status == "running":
        objects = [a for a in codec_for(world).actions() if a.name != "sleep"]
        if done >= actions_wanted or not objects or rng.random() < PLAN_SLEEP_SHARE:
            action = CutRopeAction(name="sleep", seconds=float(rng.choice(SLEEP_CHOICES)))
        else:
            action = objects[int(rng.integers(len(objects)))]
            done += 1
        plan.append(action)
        step = len(plan) - 1
        step_world(world, action, lambda _f: path.append((step, *world.candy_position(), world.candy.velocity.y)))
    return plan, path


def place_om_nom(level_data: dict, plan: list, path: list, rng: np.random.Generator) -> tuple[dict, int] | None:
    """Om Nom on a point the play's candy passes after its last object action, clear of the level's objects;
    returns (om_nom, step) or None."""
    last = max((i for i, a in enumerate(plan) if a.name != "sleep"), default=None)
    if last is None:
        return None
    start = (level_data["candy"]["x"], level_data["candy"]["y"])
    objects = [
        (o["x"], o["y"]) for kind in ("pins", "active_pins", "bubbles", "air_cushions") for o in level_data.get(kind, [])
    ]
    spots = [
        (step, x, y)
        for step, x, y, vy in path
        if step >= last and 25 <= x <= WIDTH - 25 and 150 <= y <= HEIGHT - 30 and vy > -40
        and math.dist((x, y), start) >= 100 and all(math.dist((x, y), o) >= OM_NOM_CLEARANCE for o in objects)
    ]
    if not spots:
        return None
    step, x, y = spots[int(rng.integers(len(spots)))]
    return {"x": round(x), "y": round(y)}, step


def add_spikes(level_data: dict, count: int, solution_path: list, rng: np.random.Generator) -> None:
    """Up to `count` spike bars, each kept clear of the solution's path."""
    spikes = []
    for _ in range(count * 6):
        if len(spikes) == count:
            break
        x, y = rng.uniform(20, WIDTH - 20), rng.uniform(140, HEIGHT - 20)
        angle, length = rng.uniform(0, math.pi), rng.uniform(40, 110)
        x2, y2 = x + length * math.cos(angle), y + length * math.sin(angle)
        if not (0 <= x2 <= WIDTH and 0 <= y2 <= HEIGHT):
            continue
        spike = {"x1": round(x), "y1": round(y), "x2": round(x2), "y2": round(y2)}
        if all(_point_segment((px, py), spike) > SPIKE_CLEARANCE for px, py in solution_path):
            spikes.append(spike)
    level_data["spikes"] = spikes


def mock_success_rate(level: Level, rollouts: int, seed: int) -> float:
    """Share of DeepPHY MOCK plays (uniform over what is left, one action per window) that feed Om Nom."""
    wins = 0
    for r in range(rollouts):
        rng = np.random.default_rng([seed, r])
        world = CutRopeWorld(level)
        codec = codec_for(world)
        for _ in range(MAX_STEPS):
            try:
                action = codec.parse(codec.mock(rng, []))
            except InvalidAction:
                action = None
            step_world(world, action)
            if world.state.status != "running":
                break
        wins += world.state.status == "eaten"
    return wins / rollouts


def waits_to_win(level: Level) -> bool:
    """True when waiting alone (ten of the longest sleeps) feeds Om Nom."""
    return replay(level, [WAIT] * MAX_STEPS).state.status == "eaten"


def candidate(family: int, k: int, seed: int = SEED) -> dict | None:
    """Candidate k of family `family` with its cheap MOCK estimate, or None when it is rejected."""
    rng = np.random.default_rng([seed, family, k])
    data = layout(family, rng)
    data.update(id=f"cand-{family}-{k}", box=family, om_nom={"x": -300, "y": -300})
    try:
        draft = Level.model_validate(data)
    except ValueError:
        return None
    plan, path = random_play(draft, rng, actions_wanted=int(rng.integers(1, 3)) + (family >= 3))
    placed = place_om_nom(data, plan, path, rng)
    if placed is None:
        return None
    data["om_nom"], _ = placed
    level = Level.model_validate(data)
    trace: list[tuple[float, float]] = []
    world = CutRopeWorld(level)
    for action in plan:
        step_world(world, action, lambda _f: trace.append(world.candy_position()))
        if world.state.status != "running":
            break
    if world.state.status != "eaten":
        return None
    add_spikes(data, SPIKES[family] if rng.random() < 0.7 else 0, trace, rng)
    level = Level.model_validate(data)
    if waits_to_win(level):
        return None
    mock = mock_success_rate(level, MOCK_ROLLOUTS, seed=k)
    if mock > MAX_MOCK:
        return None
    return {"family": family, "k": k, "level": data, "mock": mock}


def solution_of(c: dict) -> list[str] | None:
    """The solver's solution of a candidate (canonical texts), when it finds one that replays."""
    level = Level.model_validate(c["level"])
    solution = solve(level)
    if solution is None or replay(level, solution).state.status != "eaten":
        return None
    codec = codec_for(CutRopeWorld(level))
    return [codec.format(a) for a in solution]


# ---- the task set ----------------------------------------------------------------------------------------------
def tiered_choice(
    pool: list[dict], solved: Callable[[dict], list[str] | None], rate: Callable[[dict], float]
) -> list[dict]:
    """The 88 levels in boxes of rising difficulty, by their measured MOCK success rate (`rate`).

    Box b, hardest first, takes from the candidates not yet taken the BOX_SIZES[b] that the solver solves and whose
    rate is nearest BOX_TARGETS[b] (ties: lower k, then family). The chosen levels are then ranked from easiest to
    hardest (falling rate, then longer solution) and dealt in that order into box 1 to box 5, renamed `box<b>-<nn>`:
    the boxes' difficulty rises, and inside a box too."""
    taken: list[dict] = []
    for box in sorted(BOX_SIZES, key=lambda b: BOX_TARGETS[b]):
        used = {(c["family"], c["k"]) for c in taken}
        ranked = sorted(
            (c for c in pool if (c["family"], c["k"]) not in used),
            key=lambda c: (abs(rate(c) - BOX_TARGETS[box]), c["k"], c["family"]),
        )
        found = _solvable(ranked, solved, BOX_SIZES[box])
        if len(found) < BOX_SIZES[box]:
            raise RuntimeError("the solver left too few candidates to choose from: make more (--max-candidates)")
        taken += found
    ranked = sorted(taken, key=lambda c: (-rate(c), len(solved(c)), c["family"], c["k"]))
    result, start = [], 0
    for box, size in BOX_SIZES.items():
        for n, c in enumerate(ranked[start : start + size], 1):
            level = {**c["level"], "id": f"box{box}-{n:02d}", "box": box}
            result.append({**c, "box": box, "rate": rate(c), "solution": solved(c), "level": level})
        start += size
    return result


def _solvable(ranked: list[dict], solved: Callable[[dict], list[str] | None], count: int) -> list[dict]:
    """The first `count` of `ranked` that the solver solves."""
    found: list[dict] = []
    for c in ranked:
        if len(found) == count:
            break
        if solved(c) is not None:
            found.append(c)
    return found


def build(cache: Path, seeds: range | None, max_candidates: int) -> TaskSet | None:
    tables: dict[str, dict] = {"kept": {}, "solution": {}, "rate": {}}
    if cache.exists():
        for line in cache.read_text().splitlines():
            row = json.loads(line)
            field = next(f for f in tables if f in row)
            tables[field][(row["family"], row["k"])] = row[field]
    pool: list[dict] = []
    cache.parent.mkdir(parents=True, exist_ok=True)
    with cache.open("a") as out:

        def remember(field: str, key: tuple, compute: Callable[[], object]):
            if key not in tables[field]:
                tables[field][key] = compute()
                out.write(json.dumps({"family": key[0], "k": key[1], field: tables[field][key]}) + "\n")
                out.flush()
            return tables[field][key]

        for family in FAMILIES:
            kept = 0
            for k in seeds if seeds is not None else range(max_candidates):
                if seeds is None and kept >= POOL:
                    break  # enough to choose from
                found = remember("kept", (family, k), lambda: candidate(family, k))
                if found is not None:
                    pool.append(found)
                    kept += 1
            print(f"family {family}: {kept} candidates kept", flush=True)
        if seeds is not None:
            return None
        chosen = tiered_choice(
            pool,
            solved=lambda c: remember("solution", (c["family"], c["k"]), lambda: solution_of(c)),
            rate=lambda c: remember(
                "rate", (c["family"], c["k"]),
                lambda: mock_success_rate(Level.model_validate(c["level"]), RATE_ROLLOUTS, RATE_SEED + c["k"]),
            ),
        )
    for box in BOX_SIZES:
        rates = [c["rate"] for c in chosen if c["box"] == box]
        families = sorted({c["family"] for c in chosen if c["box"] == box})
        print(f"box {box}: {len(rates)} levels, measured MOCK rate {sum(rates) / len(rates):.3f} "
              f"({min(rates):.3f} to {max(rates):.3f}), families {families}")
    levels = [Level.model_validate(c["level"]) for c in chosen]
    solutions_of = [Solution(level_id=c["level"]["id"], actions=c["solution"]) for c in chosen]
    mean = sum(c["rate"] for c in chosen) / len(chosen)
    print(f"{len(levels)} levels, measured MOCK success rate {mean:.3f} (the paper's {TARGET_MOCK})")
    return TaskSet(levels=levels, solutions=solutions_of)


# ---- the train split -------------------------------------------------------------------------------------------
def train_levels(test: list[Level], per_family: int, max_candidates: int) -> tuple[list[Level], list[Solution]]:
    """The train split: per family the first `per_family` candidates of TRAIN_SEED that the solver solves (its
    solution replayed), named `train<family>-<nn>` in box `family`; none is laid out like a test level."""
    test_layouts = {_layout(level) for level in test}
    levels: list[Level] = []
    solutions: list[Solution] = []
    for family in FAMILIES:
        found = tried = 0
        while found < per_family and tried < max_candidates:
            c = candidate(family, tried, seed=TRAIN_SEED)
            tried += 1
            if c is None or _layout(Level.model_validate(c["level"])) in test_layouts:
                continue
            solution = solution_of(c)
            if solution is None:
                continue
            found += 1
            levels.append(Level.model_validate({**c["level"], "id": f"train{family}-{found:02d}", "box": family}))
            solutions.append(Solution(level_id=levels[-1].id, actions=solution))
        if found < per_family:
            raise RuntimeError(f"family {family}: {found} train levels in {tried} candidates: raise --max-candidates")
        print(f"family {family}: {found} train levels from {tried} candidates", flush=True)
    return levels, solutions


def with_train(task_set: TaskSet, per_family: int, max_candidates: int) -> TaskSet:
    """`task_set` with its train levels and their solutions made afresh; the test levels and theirs untouched."""
    levels, solutions = train_levels(task_set.levels, per_family, max_candidates)
    old = {level.id for level in task_set.train_levels}
    kept = [s for s in task_set.solutions if s.level_id not in old]
    return TaskSet(levels=task_set.levels, train_levels=levels, solutions=[*kept, *solutions])


def validation_set(task_set: TaskSet, last: int) -> TaskSet:
    """`task_set` with only the last `last` train levels of each family as its train split (their solutions kept):
    of a larger generated split, levels that a model trained on the shipped split, its first ones, never saw."""
    if last < 1:
        raise ValueError(f"--validation {last}: at least 1 level per family")
    kept = [level for family in FAMILIES for level in [lv for lv in task_set.train_levels if lv.box == family][-last:]]
    dropped = {level.id for level in task_set.train_levels} - {level.id for level in kept}
    return TaskSet(levels=task_set.levels, train_levels=kept,
                   solutions=[s for s in task_set.solutions if s.level_id not in dropped])


def _layout(level: Level) -> str:
    """What a level is, without its name and box."""
    return level.model_dump_json(exclude={"id", "box"})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="candidate cache (JSON lines), resumable")
    parser.add_argument(
        "--seeds", help="A:B: only make candidates A..B-1 of every family into the cache (parallel runs)"
    )
    parser.add_argument("--max-candidates", type=int, default=1600, help="candidates tried per family at most")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "data" / TASK_FILE)
    parser.add_argument("--train-only", action="store_true", help="only make the train levels, into the --out file")
    parser.add_argument("--train-per-family", type=int, default=TRAIN_PER_FAMILY, help="train levels per family")
    parser.add_argument("--validation", type=int, metavar="N",
                        help="write to --out the --from file with only its last N train levels per family")
    parser.add_argument("--from", dest="source", type=Path, help="with --validation: the task file to take them from")
    args = parser.parse_args()
    if args.validation is not None:
        if args.source is None:
            parser.error("--validation needs --from FILE")
        try:
            task_set = validation_set(read_task_set(args.source), args.validation)
        except ValueError as exc:
            parser.error(str(exc))
    else:
        if args.train_only:
            task_set = read_task_set(args.out)
        else:
            seeds = range(*map(int, args.seeds.split(":"))) if args.seeds else None
            task_set = build(args.cache, seeds, args.max_candidates)
            if task_set is None:
                return
        task_set = with_train(task_set, args.train_per_family, args.max_candidates)
    args.out.write_bytes(gzip.compress(task_set.model_dump_json().encode(), mtime=0))
    print(f"wrote {args.out}: {len(task_set.levels)} test and {len(task_set.train_levels)} train levels")


def _point_segment(p: tuple[float, float], spike: dict) -> float:
    (px, py), (ax, ay), (bx, by) = p, (spike["x1"], spike["y1"]), (spike["x2"], spike["y2"])
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / ((dx * dx + dy * dy) or 1.0)))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


if __name__ == "__main__":
    main()
