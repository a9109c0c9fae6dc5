"""Builds the shipped task set: 88 levels in five boxes (each brings in a mechanic), each with a recorded solution.

    nice -n 15 python -m icprl_envs_cutrope.build_tasks [--cache FILE] [--seeds A:B]

Deterministic and seeded: candidate k of box b is built from `numpy.random.default_rng([SEED, b, k])` alone, so the
candidates can be made in any order, in parallel (`--seeds`), and resumed from the cache (one JSON line each).
A candidate is made constructively: a random layout, a random play of it, and Om Nom put where that play takes the
candy after its last action. It is kept when waiting alone never feeds Om Nom and DeepPHY's MOCK agent solves it at
most MAX_MOCK of the time. The 88 are then chosen per box so that a fresh MOCK estimate of the chosen set is near the
paper's 11.36 % (`calibrated_choice`); the project's solver runs on each chosen one, and one that it cannot solve
within its budget is replaced. Every budget is a count, never a time, so the result does not depend on the machine.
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
from icprl_envs_cutrope.tasks import TASK_FILE

SEED = 20260
BOX_SIZES = {1: 18, 2: 18, 3: 18, 4: 17, 5: 17}  # 88 levels, as DeepPHY played
TARGET_MOCK = 0.1136  # the paper's MOCK success rate on Cut the Rope
SPIKES = {1: 1, 2: 2, 3: 1, 4: 1, 5: 3}  # spike bars tried per box (in 70 % of the candidates)
POOL = 6  # candidates kept per level wanted, to choose from
MOCK_ROLLOUTS = 24
HOLDOUT_ROLLOUTS = 24  # the fresh MOCK estimate of a chosen candidate, on seeds HOLDOUT_SEED + k
HOLDOUT_SEED = 1_000_000
CALIBRATION_ROUNDS = 12
MAX_MOCK = 0.6  # candidates MOCK solves more often than this are too easy to keep
WAIT = CutRopeAction(name="sleep", seconds=5.0)  # ten of these is the longest an agent can wait
PLAN_SLEEP_SHARE = 0.4
SPIKE_CLEARANCE = 40.0  # px between a spike and the solution's path
OM_NOM_CLEARANCE = 60.0  # px between Om Nom's mouth and any pin, active pin, bubble or air cushion (none hides him)
DEFAULT_CACHE = Path("/tmp/cutrope_candidates.jsonl")


# ---- layouts ---------------------------------------------------------------------------------------------------------
def _pin_around(rng, candy, length_factor=(1.0, 1.25)) -> dict:
    x = float(rng.uniform(20, WIDTH - 20))
    y = float(rng.uniform(15, 130))
    span = math.dist((x, y), candy)
    return {"x": round(x), "y": round(y), "length": round(span * float(rng.uniform(*length_factor)) + 1)}


def layout(box: int, rng: np.random.Generator) -> dict:
    """A random layout of box `box` (no Om Nom and no spikes yet)."""
    candy = (float(rng.uniform(90, WIDTH - 90)), float(rng.uniform(110, 230)))
    data: dict = {"candy": {"x": round(candy[0]), "y": round(candy[1])}}
    candy = (data["candy"]["x"], data["candy"]["y"])
    if box == 1:
        data["pins"] = [_pin_around(rng, candy) for _ in range(int(rng.integers(2, 4)))]
    elif box == 2:
        data["pins"] = [_pin_around(rng, candy) for _ in range(int(rng.integers(1, 3)))]
        data["bubbles"] = [{"x": round(candy[0] + rng.uniform(-70, 70)), "y": round(candy[1] + rng.uniform(60, 200))}]
    elif box == 3:
        data["pins"] = [_pin_around(rng, candy) for _ in range(int(rng.integers(1, 3)))]
        data["active_pins"] = [
            {"x": round(rng.uniform(40, WIDTH - 40)), "y": round(candy[1] + rng.uniform(40, 200)),
             "radius": round(rng.uniform(50, 90))}
            for _ in range(int(rng.integers(1, 3)))
        ]
    elif box == 4:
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


def candidate(box: int, k: int) -> dict | None:
    """Candidate k of box `box` with its MOCK rate, or None when it is rejected (the solver runs on chosen ones)."""
    rng = np.random.default_rng([SEED, box, k])
    data = layout(box, rng)
    data.update(id=f"cand-{box}-{k}", box=box, om_nom={"x": -300, "y": -300})
    try:
        draft = Level.model_validate(data)
    except ValueError:
        return None
    plan, path = random_play(draft, rng, actions_wanted=int(rng.integers(1, 3)) + (box >= 3))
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
    add_spikes(data, SPIKES[box] if rng.random() < 0.7 else 0, trace, rng)
    level = Level.model_validate(data)
    if waits_to_win(level):
        return None
    mock = mock_success_rate(level, MOCK_ROLLOUTS, seed=k)
    if mock > MAX_MOCK:
        return None
    return {"box": box, "k": k, "level": data, "mock": mock}


def solution_of(c: dict) -> list[str] | None:
    """The solver's solution of a candidate (canonical texts), when it finds one that replays."""
    level = Level.model_validate(c["level"])
    solution = solve(level)
    if solution is None or replay(level, solution).state.status != "eaten":
        return None
    codec = codec_for(CutRopeWorld(level))
    return [codec.format(a) for a in solution]


# ---- the task set ----------------------------------------------------------------------------------------------------
def choose(pool: dict[int, list[dict]], target: float) -> dict[int, list[dict]]:
    """Per box the first candidates (by k) kept, swapping in easier or harder ones until the mean MOCK rate is near
    `target`; deterministic."""
    chosen = {b: sorted(pool[b], key=lambda c: c["k"])[: BOX_SIZES[b]] for b in BOX_SIZES}
    spare = {b: sorted(pool[b], key=lambda c: c["k"])[BOX_SIZES[b]:] for b in BOX_SIZES}
    total = sum(BOX_SIZES.values())
    for _ in range(400):
        mean = sum(c["mock"] for b in chosen for c in chosen[b]) / total
        if abs(mean - target) < 0.005:
            break
        too_easy = mean > target
        best = None
        for b in BOX_SIZES:
            if not spare[b]:
                continue
            out = max(chosen[b], key=lambda c: c["mock"]) if too_easy else min(chosen[b], key=lambda c: c["mock"])
            inn = min(spare[b], key=lambda c: c["mock"]) if too_easy else max(spare[b], key=lambda c: c["mock"])
            gain = (out["mock"] - inn["mock"]) if too_easy else (inn["mock"] - out["mock"])
            if gain > 0 and (best is None or gain > best[0]):
                best = (gain, b, out, inn)
        if best is None:
            break
        _, b, out, inn = best
        chosen[b].remove(out)
        spare[b].remove(inn)
        chosen[b].append(inn)
        spare[b].append(out)
    return chosen


def calibrated_choice(
    pool: dict[int, list[dict]], solved: Callable[[dict], list[str] | None], holdout: Callable[[dict], float]
) -> tuple[list[dict], float]:
    """`choose` among the candidates the solver solves, with its target shifted until a fresh MOCK estimate of the
    chosen set (independent rollouts, which the choice never saw) is near the paper's rate: choosing on a noisy
    estimate makes the chosen set look easier for MOCK than it is. Returns the levels with their solutions, renamed
    `box<b>-<nn>` in order of rising difficulty, and that estimate."""
    target, total, fresh, previous = TARGET_MOCK, sum(BOX_SIZES.values()), None, None
    pool = {b: list(cs) for b, cs in pool.items()}
    for _ in range(CALIBRATION_ROUNDS):
        chosen = choose(pool, target)
        unsolved = [c for b in chosen for c in chosen[b] if solved(c) is None]
        if unsolved:  # choose again without them; this round does not count as a calibration
            for c in unsolved:
                pool[c["box"]].remove(c)
            continue
        keys = {(c["box"], c["k"]) for b in chosen for c in chosen[b]}
        if keys == previous:
            break  # the pool can give no easier (or harder) set
        previous = keys
        fresh = sum(holdout(c) for b in chosen for c in chosen[b]) / total
        print(f"target {target:.3f} on the choice estimate gives {fresh:.3f} on fresh rollouts", flush=True)
        if abs(fresh - TARGET_MOCK) < 0.01:
            break
        target = max(0.0, target + TARGET_MOCK - fresh)
    if fresh is None:
        raise RuntimeError("the solver left too few candidates to choose from: make more (--max-candidates)")
    result = []
    for b in BOX_SIZES:  # inside a box, difficulty rises: MOCK's fresh success rate falls, solutions get longer
        ranked = sorted(chosen[b], key=lambda c: (-holdout(c), len(solved(c)), c["k"]))
        for n, c in enumerate(ranked, 1):
            result.append({**c, "solution": solved(c), "level": {**c["level"], "id": f"box{b}-{n:02d}"}})
    return result, fresh


def build(cache: Path, seeds: range | None, max_candidates: int) -> TaskSet | None:
    done, solutions, fresh = {}, {}, {}
    if cache.exists():
        for line in cache.read_text().splitlines():
            row = json.loads(line)
            key = (row["box"], row["k"])
            if "holdout" in row:
                fresh[key] = row["holdout"]
            elif "solution" in row:
                solutions[key] = row["solution"]
            else:
                done[key] = row["kept"]
    pool: dict[int, list[dict]] = {b: [] for b in BOX_SIZES}
    with cache.open("a") as out:

        def remember(table: dict, key: tuple, field: str, compute: Callable[[], object]):
            if key not in table:
                table[key] = compute()
                out.write(json.dumps({"box": key[0], "k": key[1], field: table[key]}) + "\n")
                out.flush()
            return table[key]

        for box in BOX_SIZES:
            for k in seeds if seeds is not None else range(max_candidates):
                if seeds is None and len(pool[box]) >= POOL * BOX_SIZES[box]:
                    break  # enough to choose from
                found = remember(done, (box, k), "kept", lambda: candidate(box, k))
                if found is not None:
                    pool[box].append(found)
            print(f"box {box}: {len(pool[box])} candidates kept", flush=True)
        if seeds is not None:
            return None
        chosen, rate = calibrated_choice(
            pool,
            solved=lambda c: remember(solutions, (c["box"], c["k"]), "solution", lambda: solution_of(c)),
            holdout=lambda c: remember(
                fresh, (c["box"], c["k"]), "holdout",
                lambda: mock_success_rate(Level.model_validate(c["level"]), HOLDOUT_ROLLOUTS, HOLDOUT_SEED + c["k"]),
            ),
        )
    levels = [Level.model_validate(c["level"]) for c in chosen]
    solutions_of = [Solution(level_id=c["level"]["id"], actions=c["solution"]) for c in chosen]
    print(f"{len(levels)} levels, MOCK success rate on fresh rollouts {rate:.3f} (target {TARGET_MOCK})")
    return TaskSet(levels=levels, solutions=solutions_of)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="candidate cache (JSON lines), resumable")
    parser.add_argument("--seeds", help="A:B: only make candidates A..B-1 of every box into the cache (parallel runs)")
    parser.add_argument("--max-candidates", type=int, default=1600, help="candidates tried per box at most")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "data" / TASK_FILE)
    args = parser.parse_args()
    seeds = range(*map(int, args.seeds.split(":"))) if args.seeds else None
    task_set = build(args.cache, seeds, args.max_candidates)
    if task_set is not None:
        args.out.write_bytes(gzip.compress(task_set.model_dump_json().encode(), mtime=0))
        print(f"wrote {args.out}")


def _point_segment(p: tuple[float, float], spike: dict) -> float:
    (px, py), (ax, ay), (bx, by) = p, (spike["x1"], spike["y1"]), (spike["x2"], spike["y2"])
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / ((dx * dx + dy * dy) or 1.0)))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


if __name__ == "__main__":
    main()
