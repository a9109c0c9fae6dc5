"""Real pooltool's half of `pool_speed.py`. Runs under an interpreter with `pooltool-billiards` installed (it imports
nothing of ICPRL); simulates the given reference MOCK shots as the reference data was made (pooltool's default table,
balls and physics; V0, phi, a, b, theta = 0) and prints one JSON line: seconds spent in `pt.simulate` for breaks and
for later shots (the first call, which compiles or loads pooltool's numba cache, timed apart), and the pocketed sets.

    VENV/bin/python benchmarks/pool_speed_pooltool.py MOCK_RUNS_JSON SHOTS
"""

import json
import sys
import time

import pooltool as pt


def system_for(shot: dict, table) -> "pt.System":
    balls = {b: pt.Ball.create(b, xy=tuple(xy)) for b, xy in shot["balls_before"].items()}
    system = pt.System(table=table, balls=balls, cue=pt.Cue(cue_ball_id="cue"))
    system.cue.set_state(V0=shot["V0"], phi=shot["phi"], a=shot["a"], b=shot["b"], theta=0.0)
    return system


def pocketed(system) -> list[str]:
    return sorted({e.ids[0] for e in system.events if e.event_type == pt.EventType.BALL_POCKET})


def main() -> None:
    path, limit = sys.argv[1], int(sys.argv[2])
    runs = json.load(open(path))["runs"]
    shots = [s for run in runs for g in run["games"] for s in g["shots"]][:limit]
    table = pt.Table.default()
    first = system_for(shots[0], table)
    t0 = time.perf_counter()
    pt.simulate(first, inplace=True)  # compiles pooltool's kernels, or loads them from its numba cache
    first_call_s = time.perf_counter() - t0
    spent = {"break": 0.0, "later": 0.0}
    count = {"break": 0, "later": 0}
    sets = []
    for s in shots:
        system = system_for(s, table)
        t0 = time.perf_counter()
        pt.simulate(system, inplace=True)
        key = "break" if s["shot"] == 1 else "later"
        spent[key] += time.perf_counter() - t0
        count[key] += 1
        sets.append(pocketed(system))
    print(json.dumps({"version": pt.__version__, "first_call_s": first_call_s, "spent": spent, "count": count,
                      "pocketed": sets}))


if __name__ == "__main__":
    main()
