"""Builds the project's own 40 I-PHYRE games and their recorded solutions (`data/games.json.gz`). Deterministic.

    python -m icprl_envs_phyre.iphyre.build_tasks --reference PATH [--cache DIR] [--only NAME ...]

Each game is a seeded variant of one of I-PHYRE's 40 concept layouts (the reference file's `params`, MIT): mirrored
or not, moved across the screen, and with its gray blocks shifted sideways, so the concept stays and the geometry,
the timings and the answers change. A variant is kept only if (at DeepPHY's 10 fps and at 60 fps) the empty plan
fails, every gray block is removed by a click on its centre, nothing starts buried in a block, the project's solver
finds at least three solutions at 10 fps, and a MOCK agent solves it on at most 50 % of attempts (the easiest layouts,
support and lever, never qualify). A base whose variants never qualify (also the seesaw games that 10 fps makes
unsolvable) is replaced by a second variant of the next concept of the same group. Finished games are cached as JSON,
one file each, so a build resumes and can be split with `--only` (which writes no output).

The test split is 5 games per group, chosen so that MOCK's expected figures on it, from each game's stored rate p,
(S.R.@1 = mean p, S.R.@10 = mean 1 - (1 - p)^10), are closest to the paper's MOCK row (23.33 %, 53.33 %): of all
252^4 choices, the one with the least sum of squared relative errors (an exact search, about 2 s).
"""

from __future__ import annotations

import argparse
import gzip
import itertools
import json
import math
import zlib
from pathlib import Path

import numpy as np

from icprl_core.paper import PAPER_MOCK as PAPER_TABLE3_MOCK
from icprl_envs_phyre.iphyre.game import Game, GameParams
from icprl_envs_phyre.iphyre.physics import SCREEN, SEGMENT_RADIUS, World, run_plan
from icprl_envs_phyre.iphyre.solver import find_solutions, mock_success_rate
from icprl_envs_phyre.iphyre.tasks import GROUPS, OWN_GAMES, load_task_file

FPS_SET = (10, 60)
DEFAULT_FPS = 10
MIN_SOLUTIONS, SOLUTIONS_KEPT = 3, 5
SOLVER_TRIES = {10: 3000, 60: 1000}
MOCK_SAMPLES, MOCK_BAND = 200, (0.0, 0.5)  # hard games in, the easiest out: the paper's MOCK is 23 % @1, 53 % @10
PAPER_MOCK = tuple(round(PAPER_TABLE3_MOCK["iphyre"][k] / 100, 4) for k in (1, 10))  # S.R.@1, @10: the target
TEST_PER_GROUP, ATTEMPTS = 5, 10
MAX_VARIANTS = 12  # variants tried per base before it is given up
SHIFT_X, SHIFT_Y, GRAY_SHIFT = 60.0, 40.0, 15.0  # px: whole-scene move, and each gray block's sideways move
MARGIN = 5.0  # px kept free at the screen's sides and top
BOTTOM_ROOM = 60.0  # px kept under the lowest block, so the floor of a scene stays on screen


def _bounds(params: GameParams) -> tuple[float, float, float, float]:
    xs = [x for seg in params.block for x, _ in seg]
    ys = [y for seg in params.block for _, y in seg]
    lo_x = min([x - SEGMENT_RADIUS for x in xs] + [x - r for x, _, r in params.ball])
    hi_x = max([x + SEGMENT_RADIUS for x in xs] + [x + r for x, _, r in params.ball])
    lo_y = min([y - SEGMENT_RADIUS for y in ys] + [y - r for _, y, r in params.ball])
    return lo_x, hi_x, lo_y, max(ys)


def _shift_range(limit: float, low: float, high: float) -> tuple[float, float]:
    """The shifts within +-limit that keep the scene between `low` and `high` (no shift if none does)."""
    lo, hi = max(-limit, low), min(limit, high)
    return (lo, hi) if lo <= hi else (0.0, 0.0)


def variant(base: GameParams, rng: np.random.Generator) -> GameParams:
    """One seeded variant of a layout: mirror, move, shift the gray blocks sideways."""
    mirror = bool(rng.random() < 0.5)
    flip = (lambda x: SCREEN - x) if mirror else (lambda x: x)
    gray = [float(rng.uniform(-GRAY_SHIFT, GRAY_SHIFT)) if base.eli[i] else 0.0 for i in range(len(base.block))]
    blocks = [tuple((flip(x) + gray[i], y) for x, y in seg) for i, seg in enumerate(base.block)]
    balls = [(flip(x), y, r) for x, y, r in base.ball]
    moved = base.model_copy(update={"block": tuple(blocks), "ball": tuple(balls)})
    lo_x, hi_x, lo_y, hi_y = _bounds(moved)
    dx = rng.uniform(*_shift_range(SHIFT_X, MARGIN - lo_x, SCREEN - MARGIN - hi_x))
    dy = rng.uniform(*_shift_range(SHIFT_Y, MARGIN - lo_y, SCREEN - BOTTOM_ROOM - hi_y))
    r2 = lambda v: round(float(v), 1)  # noqa: E731 - tenths of a pixel keep the files short and exact
    return GameParams.model_validate(
        {
            **base.model_dump(),
            "block": [[[r2(x + dx), r2(y + dy)] for x, y in seg] for seg in blocks],
            "ball": [[r2(x + dx), r2(y + dy), r] for x, y, r in balls],
        }
    )


def _penetration(params: GameParams) -> list[float]:
    """Per (ball, block) pair, how deep the ball starts inside the block's capsule (0 when apart)."""
    depths = []
    for bx, by, r in params.ball:
        for (x1, y1), (x2, y2) in params.block:
            vx, vy = x2 - x1, y2 - y1
            t = max(0.0, min(1.0, ((bx - x1) * vx + (by - y1) * vy) / (vx * vx + vy * vy)))
            d = math.hypot(bx - x1 - t * vx, by - y1 - t * vy)
            depths.append(max(0.0, r + SEGMENT_RADIUS - d))
    return depths


def _clicks_hit_own_block(params: GameParams) -> bool:
    for index, block in enumerate(params.eliminable_blocks):
        world = World(params)
        if world.eliminate(index) != block:
            return False
    return True


def qualify(name: str, base: Game, params: GameParams, seed: int) -> Game | None:
    """The game if this variant meets every criterion (module docstring), else None."""
    if any(d > b + 1.0 for d, b in zip(_penetration(params), _penetration(base.params))):
        return None
    if not _clicks_hit_own_block(params) or any(run_plan(params, [], fps).solved for fps in FPS_SET):
        return None
    rng = np.random.default_rng(seed)
    rate = mock_success_rate(params, DEFAULT_FPS, rng, MOCK_SAMPLES)
    if not MOCK_BAND[0] <= rate <= MOCK_BAND[1]:
        return None
    solutions = {}
    for fps in FPS_SET:  # the default frame rate first: it decides
        found = find_solutions(params, fps, rng, want=SOLUTIONS_KEPT, max_tries=SOLVER_TRIES[fps]).solutions
        if fps == DEFAULT_FPS and len(found) < MIN_SOLUTIONS:
            return None
        if found:
            solutions[str(fps)] = tuple(found)
    return Game(
        name=name, group=base.group, concept=base.name, params=params, solutions=solutions, mock_success_rate=rate
    )


def build_game(base: Game, cache: Path, taken: set[str]) -> Game | None:
    """The first qualifying variant of a base layout not already taken (cached on disk), or None."""
    for k in range(MAX_VARIANTS):
        name = f"{base.name}_v{k}"
        if name in taken:
            continue
        seed = zlib.crc32(name.encode())
        path = cache / f"{name}.json"
        if path.exists():
            entry = json.loads(path.read_text())
            if entry is None:
                continue
            return Game.model_validate(entry)
        game = qualify(name, base, variant(base.params, np.random.default_rng(seed)), seed)
        path.write_text(json.dumps(game.model_dump(mode="json") if game else None))
        print(f"  {name}: {'kept' if game else 'rejected'}", flush=True)
        if game:
            return game
    return None


def build(reference: Path, cache: Path, only: set[str] | None) -> list[Game]:
    cache.mkdir(parents=True, exist_ok=True)
    bases = load_task_file(reference).games
    games: list[Game] = []
    for group in GROUPS:
        members = [b for b in bases if b.group == group]
        taken: set[str] = set()
        kept: list[Game] = []
        missing = 0
        for base in members:
            if only and base.name not in only:
                continue
            game = build_game(base, cache, taken)
            if game is None:
                missing += 1
            else:
                kept.append(game)
                taken.add(game.name)
        refill = iter(members * 2)  # a base that never qualified: take another variant from the group, in order
        while missing and not only and (base := next(refill, None)) is not None:
            game = build_game(base, cache, taken)
            if game is not None:
                kept.append(game)
                taken.add(game.name)
                missing -= 1
        games += kept
    return games


def expected_mock(rates: list[float]) -> tuple[float, float]:
    """MOCK's expected S.R.@1 and S.R.@10 on games of these per-attempt rates (attempts independent)."""
    p = np.asarray(rates, dtype=float)
    return float(p.mean()), float((1.0 - (1.0 - p) ** ATTEMPTS).mean())


def _totals(per_group: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Over every joint choice in these groups (row-major in the groups' choices): total MOCK wins, total S.R.@10."""
    wins, solved10 = np.zeros(1, dtype=np.int64), np.zeros(1)
    for _, w, s in per_group:
        wins = (wins[:, None] + w[None, :]).ravel()
        solved10 = (solved10[:, None] + s[None, :]).ravel()
    return wins, solved10


def choose_test(games: list[Game]) -> list[str]:
    """The test games (module docstring): TEST_PER_GROUP per group, MOCK's expected figures closest to PAPER_MOCK.

    Exact meet-in-the-middle search: the choices of the first two groups against those of the last two. For one total
    of the second half's MOCK wins the S.R.@1 error is fixed, so only the nearest S.R.@10 totals can be best. Rates are
    counted as wins of MOCK_SAMPLES plans, so equal totals compare exactly and the result is the same on every run.
    """
    groups = [[g for g in games if g.group == group] for group in GROUPS]
    per_group = []
    for members in groups:
        if len(members) < TEST_PER_GROUP or any(g.mock_success_rate is None for g in members):
            raise ValueError(f"each group needs {TEST_PER_GROUP} or more games with a MOCK rate")
        combos = np.array(list(itertools.combinations(range(len(members)), TEST_PER_GROUP)))
        wins = np.array([round(g.mock_success_rate * MOCK_SAMPLES) for g in members])
        solved10 = 1.0 - (1.0 - wins / MOCK_SAMPLES) ** ATTEMPTS
        per_group.append((combos, wins[combos].sum(axis=1), solved10[combos].sum(axis=1)))
    n, half = TEST_PER_GROUP * len(groups), len(groups) // 2
    (wins_a, s_a), (wins_b, s_b) = _totals(per_group[:half]), _totals(per_group[half:])
    target1, target10 = PAPER_MOCK
    best = (math.inf, 0, 0)
    for total in np.unique(wins_b):
        same = np.flatnonzero(wins_b == total)
        same = same[np.argsort(s_b[same], kind="stable")]
        at = np.searchsorted(s_b[same], target10 * n - s_a)
        err1 = ((wins_a + total) / (MOCK_SAMPLES * n) / target1 - 1.0) ** 2
        for k in (np.maximum(at - 1, 0), np.minimum(at, len(same) - 1)):
            cost = err1 + ((s_a + s_b[same[k]]) / n / target10 - 1.0) ** 2
            i = int(np.argmin(cost))
            if cost[i] < best[0]:
                best = (float(cost[i]), i, int(same[k[i]]))
    _, i, j = best
    shape = [len(c) for c, _, _ in per_group]
    picks = np.unravel_index(i, shape[:half]) + np.unravel_index(j, shape[half:])
    return [members[k].name for members, (combos, _, _), c in zip(groups, per_group, picks) for k in combos[c]]


def task_file(games: list[Game]) -> dict:
    """The package-data document: games in group order; the test split by `choose_test`, the other 20 train."""
    test = set(choose_test(games))
    splits = {
        "train": [g.name for g in games if g.name not in test],
        "test": [g.name for g in games if g.name in test],
    }
    return {"name": "own", "games": [g.model_dump(mode="json") for g in games], "splits": splits}


def main() -> None:
    parser = argparse.ArgumentParser(description="Build the project's own I-PHYRE games.")
    parser.add_argument("--reference", type=Path, required=True, help="the reference file whose layouts are the bases")
    parser.add_argument("--cache", type=Path, default=Path("build/iphyre_games"), help="per-game results, for resuming")
    parser.add_argument("--only", nargs="*", help="build only these base games (to split the work); writes no output")
    args = parser.parse_args()
    only = set(args.only) if args.only else None
    games = build(args.reference, args.cache, only)
    if only:
        return
    out = Path(__file__).with_name("data") / OWN_GAMES
    out.parent.mkdir(exist_ok=True)
    with gzip.GzipFile(out, "wb", mtime=0) as f:
        f.write(json.dumps(task_file(games), separators=(",", ":")).encode())
    print(f"{len(games)} games -> {out}")


if __name__ == "__main__":
    main()
