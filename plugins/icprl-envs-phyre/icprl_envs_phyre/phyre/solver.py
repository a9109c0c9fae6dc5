"""The project's own PHYRE solver and difficulty measures, by simulation (no learning, no reference data).

`scan_discrete` tries the 512 discretized actions (Cell 1–64 × Radius 1–8) in a seeded order: a fixed-size sample
first, whose solved share estimates the task's discrete solve rate, then the rest only until a first solution turns
up. `random_valid_rate` is PHYRE's measure: the share of uniform [0, 1]^3 actions that solve among those that are
valid (in the scene and overlapping nothing); invalid draws are redrawn and cost no simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from icprl_envs_phyre.phyre.codec import CellAction, PhyreCodec
from icprl_envs_phyre.phyre.simulator import TaskSimulator

DISCRETE = PhyreCodec().actions()


@dataclass
class DiscreteScan:
    sampled: int = 0  # actions of the fixed-size sample
    sampled_valid: int = 0
    sampled_solved: int = 0
    tried: int = 0  # all actions looked at, sample included
    simulations: int = 0
    solutions: list[CellAction] = field(default_factory=list)

    @property
    def share(self) -> float:
        """Estimated share of all 512 actions that solve (invalid ones count as failures, as for MOCK)."""
        return self.sampled_solved / max(self.sampled, 1)


def scan_discrete(simulator: TaskSimulator, rng: np.random.Generator, sample: int = 128) -> DiscreteScan:
    scan = DiscreteScan()
    for n, i in enumerate(rng.permutation(len(DISCRETE))):
        in_sample = n < sample
        if not in_sample and scan.solutions:
            break
        action = DISCRETE[i]
        outcome = simulator.evaluate(action.normalized())
        scan.tried += 1
        scan.simulations += int(outcome.valid)
        if in_sample:
            scan.sampled += 1
            scan.sampled_valid += int(outcome.valid)
            scan.sampled_solved += int(outcome.solved)
        if outcome.solved:
            scan.solutions.append(action)
    return scan


def random_valid_rate(simulator: TaskSimulator, rng: np.random.Generator, valid: int) -> tuple[int, int, int]:
    """(solved, valid, drawn) over uniform continuous actions until `valid` of them were simulated."""
    solved = simulated = drawn = 0
    while simulated < valid and drawn < 100 * valid:
        drawn += 1
        outcome = simulator.evaluate(tuple(float(v) for v in rng.random(3)))
        if outcome.valid:
            simulated += 1
            solved += int(outcome.solved)
    return solved, simulated, drawn
