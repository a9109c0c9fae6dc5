"""The `icprl train-policy` command (SPEC §8), added to the core's CLI by this plugin."""

from __future__ import annotations

import json
from pathlib import Path

import click
from pydantic import ValidationError


@click.command("train-policy")
@click.option("--env", "envs", multiple=True, required=True, help="Environment to train on (repeatable).")
@click.option("--model", type=click.Path(path_type=Path, exists=True, file_okay=False), required=True,
              help="The base model folder (also the frozen KL reference).")
@click.option("--out", type=click.Path(path_type=Path), required=True, help="Checkpoint folder (resumed if present).")
@click.option("--split", default="train", show_default=True)
@click.option("--tasks", type=click.IntRange(min=1), default=None, help="First N tasks of the split per env.")
@click.option("--steps", type=click.IntRange(min=1), default=100, show_default=True, help="Groups (one task each).")
@click.option("--group", type=click.IntRange(min=2), default=8, show_default=True, help="G rollouts per task.")
@click.option("--lr", type=float, default=1e-6, show_default=True)
@click.option("--beta", type=float, default=0.001, show_default=True, help="KL weight against the reference.")
@click.option("--epsilon", type=float, default=0.2, show_default=True, help="Ratio clip.")
@click.option("--gamma-turn", type=float, default=0.95, show_default=True)
@click.option("--temperature", type=float, default=0.7, show_default=True)
@click.option("--top-p", type=float, default=0.95, show_default=True)
@click.option("--max-new-tokens", type=click.IntRange(min=1), default=64, show_default=True)
@click.option("--attempts", type=click.IntRange(min=1), default=None, help="At most K attempts (turns) per rollout.")
@click.option("--updates", type=click.IntRange(min=1), default=1, show_default=True, help="Gradient steps per group.")
@click.option("--constrain-to-actions", is_flag=True, help="Sample only the env codec's enumerated actions.")
@click.option("--save-every", type=click.IntRange(min=1), default=10, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--device", default="cpu", show_default=True)
@click.option("--dtype", default="float32", show_default=True)
@click.option("--env-option", "env_opts", multiple=True, help="KEY=VALUE for every env, or ENV:KEY=VALUE.")
def train_policy_command(envs, model, out, env_opts, **options) -> None:
    """Turn-Aware GRPO of a local VLM policy; progress (reward, KL, clip fraction) per step, resumable."""
    from icprl_core.cli import env_options
    from icprl_models_hf.train_policy import GRPOConfig, train_policy

    try:
        config = GRPOConfig(envs=list(envs), model=str(model), env_options=env_options(env_opts, list(envs)),
                            **options)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise click.ClickException(f"{'.'.join(map(str, first['loc']))}: {first['msg']}") from None

    def show(row: dict) -> None:
        update = (f"kl {row['kl']:.5f} clip {row['clip_fraction']:.3f} loss {row['loss']:.4f}" if row["updated"]
                  else "no spread, no update")
        click.echo(f"step {row['step']:>4} {row['env']} {row['task_id']}: reward {row['reward']:.3f} "
                   f"solved {row['solved']:.2f} {update}", err=True)

    try:
        figures = train_policy(config, out, on_step=show)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(json.dumps(figures))
