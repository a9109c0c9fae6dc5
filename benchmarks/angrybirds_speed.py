"""Shots simulated per second on one core, without rendering, over the 34 test levels (MOCK shots, seeded).

No baseline is measured: the real game (Science Birds, which DeepPHY drives by screen clicks) is not run here. The
script prints ours alone, with the simulated seconds a shot takes to come to rest in our own simulator. Run:
    python benchmarks/angrybirds_speed.py [--episodes 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from icprl_envs_angrybirds.codec import AngryBirdsCodec
from icprl_envs_angrybirds.physics import World
from icprl_envs_angrybirds.tasks import packaged_tasks


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=3, help="MOCK episodes per level")
    args = parser.parse_args()
    tasks, codec = packaged_tasks(), AngryBirdsCodec()
    rng = np.random.default_rng(0)
    shots = steps = 0
    cpu = 0.0
    for task_id in tasks.splits["test"]:
        for _ in range(args.episodes):
            world = World(tasks.levels[task_id])
            while world.birds_left and not world.solved:
                shot = codec.parse(codec.mock(rng, []))
                start = time.process_time()
                report = world.shoot(shot.angle, shot.power)
                cpu += time.process_time() - start
                shots, steps = shots + 1, steps + report.steps
    sim_seconds = steps * 0.02
    print(f"{shots} shots, {steps} physics steps of 0.02 s, {cpu:.2f} CPU s on one core")
    print(f"shots simulated per second (no rendering): {shots / cpu:.1f}")
    print(f"physics steps per second: {steps / cpu:.0f}")
    print(f"simulated s per CPU s: {sim_seconds / cpu:.0f} ({sim_seconds / shots:.2f} simulated s per shot until at rest, "
          "in our simulator)")
    print("baseline: none measured (the real game is not run here)")


if __name__ == "__main__":
    main()
