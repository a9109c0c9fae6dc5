"""Speed of the `phyre` simulator: complete simulations per second on one core, random valid actions, no rendering.

Times are this process's CPU time (the machine is shared, so wall time would measure the neighbours).
Baseline: a bare Box2D loop that builds the same world (same bodies, same ball) and steps it exactly as many steps as
our run took, with no goal test, no early-stop test and no action checks, measured in the same run on the same
(task, action) pairs. Prints both rates, ours as a share of the bare loop's rate, and the time ratio. Targets:
>= 300 simulations/s and at most 1.5x the bare loop's time (at least 0.67x its rate).

    nice -n 15 python benchmarks/phyre_speed.py [--reference PATH] [--tasks-per-template 4] [--actions 5]
"""

from __future__ import annotations

import argparse
import time

import Box2D
import numpy as np

from icprl_core.testing import reference_path
from icprl_envs_phyre.phyre.physics import GRAVITY, POSITION_ITERATIONS, TIME_STEP, VELOCITY_ITERATIONS, to_metres
from icprl_envs_phyre.phyre.physics import DENSITY, FRICTION, RESTITUTION
from icprl_envs_phyre.phyre.simulator import TaskSimulator
from icprl_envs_phyre.phyre.tasks import load_task_file


def bare_run(simulator: TaskSimulator, ball, steps: int) -> None:
    world = Box2D.b2World(gravity=GRAVITY, doSleep=True)
    for body_def, fixtures in simulator.compiled.bodies:
        body = world.CreateBody(body_def)
        for fixture in fixtures:
            body.CreateFixture(fixture)
    user = world.CreateDynamicBody(position=(to_metres(ball.x), to_metres(ball.y)))
    user.CreateFixture(shape=Box2D.b2CircleShape(radius=to_metres(ball.radius)), density=DENSITY, friction=FRICTION,
                       restitution=RESTITUTION)  # fmt: skip
    for _ in range(steps):
        world.Step(TIME_STEP, VELOCITY_ITERATIONS, POSITION_ITERATIONS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", default=reference_path("phyre", "ball_tasks_dev.json.gz"),
                        help="PHYRE's dev scenes (default: shared/reference/phyre/ball_tasks_dev.json.gz)")
    parser.add_argument("--tasks-per-template", type=int, default=4)
    parser.add_argument("--actions", type=int, default=5, help="random valid actions per task")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.reference is None:
        parser.error("no shared/reference/phyre/ball_tasks_dev.json.gz here: pass --reference PATH")
    tasks = load_task_file(args.reference)
    per_template: dict[str, int] = {}
    chosen = []
    for task in tasks:
        if per_template.get(task.template, 0) < args.tasks_per_template:
            per_template[task.template] = per_template.get(task.template, 0) + 1
            chosen.append(task)
    rng = np.random.default_rng(args.seed)
    plan = []  # (simulator, action) pairs drawn up front so both loops see the same work
    for task in chosen:
        simulator = TaskSimulator(task)
        drawn = 0
        while drawn < args.actions:
            action = tuple(float(v) for v in rng.random(3))
            if simulator.is_valid(action):
                plan.append((simulator, action))
                drawn += 1
    start = time.process_time()
    runs = [(sim, sim.evaluate(action)) for sim, action in plan]
    ours = time.process_time() - start
    start = time.process_time()
    for sim, outcome in runs:
        bare_run(sim, outcome.ball, outcome.result.steps)
    bare = time.process_time() - start
    n = len(runs)
    steps = sum(o.result.steps for _, o in runs)
    print(f"{n} complete simulations over {len(chosen)} reference dev scenes, {steps / n:.0f} steps on average")
    print(f"phyre simulator: {n / ours:.0f} simulations/s ({ours:.2f} s)")
    print(f"bare Box2D loop (baseline): {n / bare:.0f} simulations/s ({bare:.2f} s)")
    print(f"ours runs at {bare / ours:.2f}x the bare loop's rate (takes {ours / bare:.2f}x its time; target <= 1.5x "
          "the time, >= 300 simulations/s)")


if __name__ == "__main__":
    main()
