"""The `icprl train-policy` and `icprl sft-data` commands (SPEC §8), added to the core's CLI by this plugin."""

from __future__ import annotations

import json
from pathlib import Path

import click
from pydantic import ValidationError

from icprl_core.validation import first_error

FOLDER = click.Path(path_type=Path, exists=True, file_okay=False)


class ManyValues(click.Option):
    """A repeatable option that also takes every value up to the next option: `--runs A B --runs C`."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, multiple=True, **kwargs)

    def add_to_parser(self, parser, ctx) -> None:
        super().add_to_parser(parser, ctx)
        for name in self.opts:
            option = parser._long_opt.get(name) or parser._short_opt.get(name)
            process = option.process

            def greedy(value, state, process=process) -> None:
                process(value, state)
                while state.rargs and not state.rargs[0].startswith("-"):
                    process(state.rargs.pop(0), state)

            option.process = greedy


def _config(cls, **fields):
    try:
        return cls(**fields)
    except ValidationError as exc:
        raise click.ClickException(first_error(exc)) from None


def build_sft_data(runs, curated, single, max_samples, envs, out: Path) -> dict:
    """The multi-attempt set of `runs`, or with `single` the curated solving actions capped to its size."""
    from icprl_models_hf.sft_data import SFTDataError, from_curated, from_runs

    try:
        if not single:
            if not runs:
                raise click.UsageError("give --runs DIR [DIR ...] (finished `icprl bench` runs), or --data")
            return from_runs(runs, out, envs or None)
        if curated is None:
            raise click.UsageError("--single needs --curated DATA (an `icprl curate` dataset)")
        cap = max_samples
        if cap is None and runs:  # the multi-attempt set's size, counted without writing it where it would stay
            import tempfile

            with tempfile.TemporaryDirectory() as scratch:
                cap = from_runs(runs, Path(scratch), envs or None)["conversations"]
        return from_curated(curated, out, cap=cap, envs=envs or None)
    except (SFTDataError, KeyError, FileNotFoundError) as exc:
        raise click.ClickException(str(exc).strip("'\"")) from None


def sft_data_options(command):
    for option in reversed([
        click.option("--runs", cls=ManyValues, type=FOLDER,
                     help="Finished `icprl bench` runs (DIR [DIR ...]): their solved episodes, multi-attempt."),
        click.option("--single", is_flag=True,
                     help="The `single` ablation: first-attempt successes from --curated, one turn each, capped to "
                          "the number of multi-attempt conversations of --runs (or --max-samples)."),
        click.option("--curated", type=FOLDER, default=None, help="An `icprl curate` dataset (for --single)."),
        click.option("--max-samples", type=click.IntRange(min=1), default=None, help="Cap of the --single set."),
    ]):
        command = option(command)
    return command


@click.command("sft-data")
@sft_data_options
@click.option("--env", "envs", multiple=True, help="Only these environments (repeatable; default: all in the data).")
@click.option("--out", type=click.Path(path_type=Path), required=True, help="Dataset folder (icprl-sft-v1).")
def sft_data_command(runs, single, curated, max_samples, envs, out) -> None:
    """Write policy-SFT conversations (icprl-sft-v1: JSON lines with image files) from runs or a curated dataset."""
    click.echo(json.dumps(build_sft_data(runs, curated, single, max_samples, list(envs), out)))


@click.command("train-policy")
@click.option("--method", type=click.Choice(["grpo", "sft"]), default="grpo", show_default=True,
              help="grpo: Turn-Aware GRPO on rollouts (the default); sft: supervised fine-tuning on conversations.")
@click.option("--env", "envs", multiple=True, help="Environment to train on (repeatable; GRPO needs one; SFT: a filter).")
@click.option("--model", type=FOLDER, default=None,
              help="The base model folder (GRPO: also the frozen KL reference, unless --init).")
@click.option("--init", type=FOLDER, default=None,
              help="GRPO: start from this checkpoint (an SFT --out folder), also the frozen KL reference.")
@click.option("--out", type=click.Path(path_type=Path), required=True, help="Checkpoint folder (resumed if present).")
@click.option("--data", type=FOLDER, default=None, help="SFT: an icprl-sft-v1 dataset (`icprl sft-data`).")
@sft_data_options
@click.option("--epochs", type=click.IntRange(min=1), default=3, show_default=True, help="SFT: passes over the turns.")
@click.option("--batch-size", type=click.IntRange(min=1), default=4, show_default=True, help="SFT: turns per step.")
@click.option("--schedule", type=click.Choice(["constant", "linear"]), default="constant", show_default=True,
              help="SFT: the learning rate constant, or falling linearly from --lr to 0 over the run's steps.")
@click.option("--loss-on", type=click.Choice(["all", "solving"]), default="all", show_default=True,
              help="SFT: the answers of every turn, or of the solving turn only.")
@click.option("--lora", is_flag=True, help="SFT: train a LoRA adapter (peft) instead of the full model.")
@click.option("--lora-rank", type=click.IntRange(min=1), default=16, show_default=True)
@click.option("--lora-alpha", type=float, default=32.0, show_default=True)
@click.option("--split", default="train", show_default=True)
@click.option("--tasks", type=click.IntRange(min=1), default=None, help="First N tasks of the split per env.")
@click.option("--steps", type=click.IntRange(min=1), default=None,
              help="GRPO: groups, one task each (default 100); SFT: stop after this many steps (default: --epochs).")
@click.option("--group", type=click.IntRange(min=2), default=8, show_default=True, help="G rollouts per task.")
@click.option("--lr", type=float, default=None, help="Learning rate (default: GRPO 1e-6, the paper's; SFT 1e-5).")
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
def train_policy_command(method, envs, model, init, out, data, runs, single, curated, max_samples, epochs,
                         batch_size, schedule, loss_on, lora, lora_rank, lora_alpha, env_opts, **options) -> None:
    """Train a local VLM policy: Turn-Aware GRPO (default) or SFT; progress per step, resumable checkpoints.

    The paper's pipeline: `icprl bench` an expert, `--method sft --runs RUN`, then `--method grpo --init SFT_OUT`."""
    from icprl_core.cli import env_options

    if model is None and not (method == "grpo" and init is not None):
        raise click.UsageError("--model is required" + (" (or --init)" if method == "grpo" else ""))
    if method == "sft":
        train_sft_command(envs, model, out, data, runs, single, curated, max_samples, epochs, batch_size, schedule,
                          loss_on, lora, lora_rank, lora_alpha, options)
        return
    from icprl_models_hf.train_policy import GRPOConfig, train_policy

    if not envs:
        raise click.UsageError("--method grpo needs --env (repeatable)")
    options = {k: v for k, v in options.items() if v is not None}
    config = _config(GRPOConfig, envs=list(envs), model=str(model or init), init=str(init) if init else None,
                     env_options=env_options(env_opts, list(envs)), **options)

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


def train_sft_command(envs, model, out, data, runs, single, curated, max_samples, epochs, batch_size, schedule, loss_on,
                      lora, lora_rank, lora_alpha, options) -> None:
    from icprl_models_hf.sft import SFTConfig, train_sft

    if data is None:  # build the conversations into the checkpoint folder, once
        data = Path(out) / "data"
        if not (data / "manifest.json").exists():
            manifest = build_sft_data(runs, curated, single, max_samples, list(envs), data)
            click.echo(f"{manifest['conversations']} conversations, {manifest['turns']} turns in {data}", err=True)
    elif runs or single:
        raise click.UsageError("give either --data or --runs/--single, not both")
    fields = {k: options[k] for k in ("steps", "lr", "save_every", "seed", "device", "dtype") if options[k] is not None}
    config = _config(SFTConfig, data=str(data), model=str(model), epochs=epochs, batch_size=batch_size,
                     schedule=schedule, loss_on=loss_on, lora=lora, lora_rank=lora_rank, lora_alpha=lora_alpha, **fields)

    def show(row: dict) -> None:
        click.echo(f"step {row['step']:>4} epoch {row['epoch']}: loss {row['loss']:.4f}", err=True)

    try:
        figures = train_sft(config, out, on_step=show)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(json.dumps({k: v for k, v in figures.items() if k != "losses"} | {"loss_last": figures["losses"][-1]
                                                                                 if figures["losses"] else None}))
