"""Fidelity of `cutrope`'s ropes: the largest stretch of a rope while the candy swings hard (the game's ropes do not
stretch: Verlet point masses under "no longer than" constraints).

Ours: a chain of slide joints (min 0, max one segment) with 6 substeps per frame, plus the end-to-end "no longer than"
joint. Baselines: the same chain without the end-to-end joint, and a chain of pin joints (fixed distance, what a chain
of pivot joints amounts to) at 1 substep per frame, the naive build. Target: under 5 % for ours.

    nice -n 15 python benchmarks/cutrope_stretch.py
"""

from __future__ import annotations

import math

import pymunk

from icprl_envs_cutrope import physics
from icprl_envs_cutrope.levels import Level

SPEEDS = (0.0, 400.0, 800.0, 1200.0, 1500.0)  # px/s thrown down, from a taut horizontal rope
PIN, CANDY, LENGTH = (160.0, 240.0), (300.0, 240.0), 140.0


def ours(speed: float, end_to_end: bool = True) -> float:
    level = Level.model_validate(
        {"id": "swing", "candy": {"x": CANDY[0], "y": CANDY[1]}, "om_nom": {"x": -300, "y": -300},
         "pins": [{"x": PIN[0], "y": PIN[1]}]}
    )
    world = physics.CutRopeWorld(level)
    if not end_to_end:
        world.space.remove(world.pin_ropes[0].constraints.pop())
    world.candy.velocity = (0.0, speed)
    worst = [0.0]
    world.run(3.0, lambda _f: worst.__setitem__(0, max(worst[0], world.max_stretch())))
    return worst[0]


def pin_joint_chain(speed: float) -> float:
    space = pymunk.Space()
    space.gravity = (0.0, physics.GRAVITY)
    n = math.ceil(LENGTH / physics.SEGMENT)
    bodies, previous = [], space.static_body
    for k in range(1, n + 1):
        mass = physics.CANDY_MASS if k == n else physics.PARTICLE_MASS
        body = pymunk.Body(mass, float("inf"))
        body.position = (PIN[0] + (CANDY[0] - PIN[0]) * k / n, PIN[1])
        anchor = PIN if previous is space.static_body else (0.0, 0.0)
        space.add(body, pymunk.PinJoint(previous, body, anchor, (0.0, 0.0)))
        bodies.append(body)
        previous = body
    bodies[-1].velocity = (0.0, speed)
    worst = 0.0
    for _ in range(3 * physics.FPS):
        space.step(1.0 / physics.FPS)
        points = [PIN, *[tuple(b.position) for b in bodies]]
        path = sum(math.dist(a, b) for a, b in zip(points, points[1:]))
        worst = max(worst, path / LENGTH - 1.0)
    return worst


def main() -> None:
    print("max rope stretch during a 3 s swing (candy thrown down from a taut horizontal 140 px rope)")
    print(f"{'speed px/s':>10} {'ours':>8} {'no end joint':>13} {'pin chain 1 substep':>20}")
    for speed in SPEEDS:
        print(f"{speed:>10.0f} {ours(speed):>8.2%} {ours(speed, end_to_end=False):>13.2%} "
              f"{pin_joint_chain(speed):>20.2%}")
    print("target for ours: < 5.00 % (the game's ropes do not stretch)")


if __name__ == "__main__":
    main()
