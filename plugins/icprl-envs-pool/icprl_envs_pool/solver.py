"""The project's own solver for a pool game: seeded MOCK-style rollouts of untried options, the first one that
pockets the 9 within 15 shots is the game's recorded solution (a list of option texts)."""

from __future__ import annotations

import numpy as np

from icprl_envs_pool.codec import PoolCodec
from icprl_envs_pool.physics import BallSystem, default_physics
from icprl_envs_pool.play import MAX_SHOTS, take_shot
from icprl_envs_pool.rules import NINE


def play(balls: dict[str, tuple[float, float]], shots: list[str], codec: PoolCodec) -> tuple[bool, int]:
    """Replay option texts from a rack under DeepPHY's protocol, shot by shot as the env plays them:
    (9 pocketed, shots used)."""
    system = BallSystem(default_physics(), dict(balls))
    for k, text in enumerate(shots, start=1):
        if NINE in take_shot(system, codec.parse(text)).pocketed:
            return True, k
    return False, len(shots)


def solve(balls: dict[str, tuple[float, float]], seed: int, codec: PoolCodec, rollouts: int = 40) -> list[str] | None:
    """Up to `rollouts` seeded random games of distinct options; the shots of the first that wins, else None."""
    rng = np.random.Generator(np.random.PCG64(seed))
    options = codec.actions()
    for _ in range(rollouts):
        order = rng.permutation(len(options))[:MAX_SHOTS]
        texts = [codec.format(options[i]) for i in order]
        won, used = play(balls, texts, codec)
        if won:
            return texts[:used]
    return None
