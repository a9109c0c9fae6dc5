"""`icprl show`: a task as PNG (raw or annotated), or an attempt of a finished run replayed as an animated GIF."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from icprl_core.env import act, start
from icprl_core.plugins import registry
from icprl_core.results import EPISODES, ResultsFile

GIF_FRAME_MS = 400


def render_task_png(env_name: str, task_id: str | None, split: str, annotated: bool, options: dict, out: Path) -> Path:
    env = registry().make_environment(env_name, **options)
    task_id = task_id or env.task_ids(split)[0]
    start(env, task_id)
    obs = env.observation
    Image.fromarray(obs.annotated if annotated else obs.image).save(out, format="PNG")
    return out


def render_attempt_gif(
    run_dir: Path, env_name: str, task_id: str | None, attempt: int, run: int, options: dict[str, Any], out: Path
) -> Path:
    """Replay an attempt of a recorded episode in the (deterministic) simulator and write its frames as a GIF."""
    records = [r for r in ResultsFile(Path(run_dir) / EPISODES).load() if r.env == env_name and r.run == run]
    if task_id is not None:
        records = [r for r in records if r.task_id == task_id]
    if not records:
        raise ValueError(f"{run_dir}: no recorded episode of {env_name} (task {task_id or 'any'}, run {run})")
    record = records[0]
    if not 1 <= attempt <= len(record.attempts):
        raise ValueError(f"episode {record.task_id} has attempts 1..{len(record.attempts)}, not {attempt}")
    env = registry().make_environment(env_name, **options)
    env.record_keyframes = True
    start(env, record.task_id, record.seed)
    protocol = env.protocol  # after the reset, as the runner reads it
    frames: list[np.ndarray] = []
    for past in record.attempts[:attempt]:
        if past.index > 1 and protocol.resets_between_attempts:
            start(env, record.task_id, record.seed)
        texts = [s.action_text for s in past.steps] if past.steps else [past.action_text]
        for text in texts:
            before = env.observation.image
            info = act(env, text)[3]
            if past.index == attempt:
                frames += [before] + list(info.get("keyframes") or [])
    if not frames:
        raise ValueError("the attempt produced no frames")
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=GIF_FRAME_MS, loop=0)
    return out
