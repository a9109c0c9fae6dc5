"""Speed of the pymunk Kinetix world: environment steps per second on one core, without rendering, over the 74
official levels (random actions held for 16 steps, as DeepPHY drives it), per size; target >= 5,000 on small and
medium levels. Steps per CPU second of this process (`time.process_time`) are the per-core figure; wall-clock steps
per second are printed too, and fall below it when other processes share the core.

No baseline is run: real Kinetix (jax) is not driven by this script, so it prints ours alone and says so. The
reference data's README timed real Kinetix separately, on four levels, not on this workload (311-656 steps/s in a
Python loop of its jitted step, 703-2,469 as one compiled scan); that is context, not a ratio.

    python benchmarks/kinetix_speed.py [--level-dir PATH] [--episodes 3]
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict

import numpy as np

from icprl_envs_kinetix.codec import codec_for_level
from icprl_envs_kinetix.physics import EVENT_NONE, MOTOR_VALUES, KinetixWorld
from icprl_envs_kinetix.tasks import OfficialLevels, official_level_dir


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--level-dir", "--wheel", dest="level_dir")
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    level_dir = args.level_dir or official_level_dir()
    if level_dir is None:
        parser.error("needs the official Kinetix levels: pip install --no-deps kinetix-env, or --level-dir PATH")
    levels = OfficialLevels(level_dir)
    steps, seconds, cpu = defaultdict(int), defaultdict(float), defaultdict(float)
    for index, task_id in enumerate(levels.index.ids("test")):
        level = levels.level(task_id)
        codec = codec_for_level(level)
        rng = np.random.default_rng(index)
        for _ in range(args.episodes):
            plan = [codec.sample(rng) for _ in range(16)]
            started, started_cpu = time.perf_counter(), time.process_time()
            world = KinetixWorld(level)  # setup counted, as in the reference trial
            done = False
            for action in plan:
                motors = tuple(MOTOR_VALUES[v] for v in action.motors)
                thrusters = tuple(float(v) for v in action.thrusters)
                for _ in range(16):
                    steps[task_id[0]] += 1
                    if world.step(motors, thrusters) != EVENT_NONE:
                        done = True
                        break
                if done:
                    break
            seconds[task_id[0]] += time.perf_counter() - started
            cpu[task_id[0]] += time.process_time() - started_cpu
    print("environment steps per second, one core, no rendering (official levels, random actions):")
    for size in ("s", "m", "l"):
        print(f"  {size}: {steps[size] / cpu[size]:8.0f} steps per CPU second ({steps[size] / seconds[size]:.0f} per wall "
              f"second) over {steps[size]} steps  (target >= 5,000 on s, m)")
    total = sum(steps.values()) / sum(cpu.values())
    print(f"  all: {total:8.0f} steps per CPU second")
    print("baseline real Kinetix: not run by this script (no same-run ratio)")


if __name__ == "__main__":
    main()
