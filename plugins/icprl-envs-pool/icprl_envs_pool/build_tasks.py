"""Build the project's pool games: seeded racks (seed = game number) and a recorded solution for each, found by
the rollout solver (which plays each shot with the env's own step, `play.take_shot`). Games 0-99 are the `test`
split (the benchmark's 100 games), 100-199 the `train` split. Deterministic; resumable (games already in the output
are kept while their solutions still replay) and splittable by range.

    python -m icprl_envs_pool.build_tasks [--games 200] [--start 0] [--stop 200] [--out PATH]
"""

from __future__ import annotations

import argparse
import gzip
import json
from importlib import resources
from pathlib import Path

from icprl_core.tasks import read_json_file

from icprl_envs_pool.codec import PoolCodec
from icprl_envs_pool.play import MAX_SHOTS
from icprl_envs_pool.solver import play, solve
from icprl_envs_pool.tasks import GAMES_FILE, seeded_rack

SOLVER_SEED = 7_000_000  # the solver's rollouts for game g use seed SOLVER_SEED + g
TEST_GAMES = 100  # games below this number are the test split, the rest train


def _read(path: Path) -> dict[int, dict]:
    if not path.exists():
        return {}
    return {int(g["game"]): g for g in read_json_file(path, "games file")["games"]}


def _write(path: Path, games: dict[int, dict]) -> None:
    splits = {"test": [f"game-{g}" for g in sorted(games) if g < TEST_GAMES],
              "train": [f"game-{g}" for g in sorted(games) if g >= TEST_GAMES]}
    doc = {"source": "icprl_envs_pool.build_tasks", "max_shots": MAX_SHOTS, "splits": splits,
           "games": [games[g] for g in sorted(games)]}
    path.write_bytes(gzip.compress(json.dumps(doc, separators=(",", ":")).encode(), mtime=0))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--games", type=int, default=200)
    parser.add_argument("--start", type=int, default=0)
    parser.add_argument("--stop", type=int, default=None)
    parser.add_argument("--out", type=Path, default=Path(str(resources.files("icprl_envs_pool").joinpath(GAMES_FILE))))
    args = parser.parse_args(argv)
    codec = PoolCodec()
    games = _read(args.out)
    for g in range(args.start, min(args.stop if args.stop is not None else args.games, args.games)):
        balls = seeded_rack(g)
        if g in games:
            won, used = play(balls, games[g]["solution"], codec)
            if won:  # kept: its recorded solution still wins under the current physics (cut where it wins)
                games[g]["solution"] = games[g]["solution"][:used]
                continue
        solution = solve(balls, SOLVER_SEED + g, codec)
        if solution is None:
            print(f"game-{g}: no solution found, left out", flush=True)
            continue
        assert play(balls, solution, codec)[0], "a recorded solution must replay"
        games[g] = {"game": g, "task_id": f"game-{g}", "seed": g, "balls": balls, "solution": solution}
        print(f"game-{g}: solved in {len(solution)} shots", flush=True)
        _write(args.out, games)
    _write(args.out, games)


if __name__ == "__main__":
    main()
