"""Speed of the `cutrope` simulator: simulated seconds per wall second on one core, without rendering.

No baseline is measured: the real game (which DeepPHY drives on screen, in real time) is not run here; the script
prints ours alone. Each of the shipped levels is played with its recorded solution, then left to run to the end of its 10 actions'
longest wait; the physics alone is timed (no rendering, no keyframes).

    nice -n 15 python benchmarks/cutrope_speed.py [--levels N]
"""

from __future__ import annotations

import argparse
import time

from icprl_envs_cutrope.codec import CutRopeCodec
from icprl_envs_cutrope.physics import CutRopeWorld
from icprl_envs_cutrope.play import step_world
from icprl_envs_cutrope.tasks import read_task_set

TAIL = 5.0  # seconds run after each solution (or until the candy is eaten or lost)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=88)
    args = parser.parse_args()
    task_set = read_task_set()
    solutions = {s.level_id: s.actions for s in task_set.solutions}
    codec = CutRopeCodec()
    simulated = wall = cpu = 0.0
    bodies = []
    for level in task_set.levels[: args.levels]:
        for actions in (solutions[level.id], []):  # the solution, and waiting alone
            world = CutRopeWorld(level)
            bodies.append(len(world.space.bodies))
            start, start_cpu = time.perf_counter(), time.process_time()
            for text in actions:
                step_world(world, codec.parse(text))
            if world.state.status == "running":
                world.run(TAIL)
            wall += time.perf_counter() - start
            cpu += time.process_time() - start_cpu
            simulated += world.state.time
    print(f"levels: {min(args.levels, len(task_set.levels))}, bodies per world: {min(bodies)}-{max(bodies)}")
    print(f"simulated {simulated:.1f} s in {wall:.2f} s wall: {simulated / wall:.0f} simulated s per wall s")
    print(f"({cpu:.2f} s of this process's CPU time: {simulated / cpu:.0f} simulated s per CPU s; the two differ when"
          " the core is shared)")
    print("baseline: none measured (the real game is not run here; played on screen it runs in real time)")


if __name__ == "__main__":
    main()
