"""The original simulator's half of `iphyre_speed.py`. Runs in a virtualenv with iphyre==0.2.3 and pymunk 6 (it
imports nothing of ICPRL); prints one JSON line with the simulated seconds per wall second and per CPU second.

    VENV/bin/python benchmarks/iphyre_speed_original.py simulate|step FPS
"""

import json
import os
import sys
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

from iphyre.games import GAMES  # noqa: E402
from iphyre.simulator import IPHYRE  # noqa: E402

MAX_TIME = 15


def run(mode: str, fps: int) -> dict:
    """All games, 15 s each with no clicks: the batch `simulate([])` call, or DeepPHY's `env.step` loop."""
    simulated, start, cpu = 0.0, time.perf_counter(), time.process_time()
    for game in GAMES:
        env = IPHYRE(game, fps=fps)
        env.reset()
        if mode == "simulate":
            simulated += env.simulate([])[2]
        else:
            clock, done = 0.0, False
            while clock < MAX_TIME and not done:
                _, _, done = env.step([0.0, 0.0])
                clock += 1 / fps
            simulated += clock
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"mode": mode, "fps": fps, "sim_s_per_wall_s": simulated / wall, "sim_s_per_cpu_s": simulated / cpu}


if __name__ == "__main__":
    print(json.dumps(run(sys.argv[1], int(sys.argv[2]))))
