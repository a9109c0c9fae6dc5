"""The `icprl` command (SPEC §8). Plugins add subcommands through `icprl_register_commands(cli)`."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, get_args

import click
from pydantic import ValidationError

from icprl_core.bench import BenchConfig, BenchError, default_out, run_bench
from icprl_core.curate import CurateConfig
from icprl_core.metrics import last_attempt
from icprl_core.models import AgentConfig, SearchConfig, Usage, total_usage
from icprl_core.plugins import KINDS, RegistryError, registry
from icprl_core.protocols import ExecutorError
from icprl_core.validation import first_error, untrusted_json

DEFAULT_TASKS = 10  # the no-option default: a short, honest pass over every installed env


def default(model: type, field: str) -> Any:
    """A configuration's default, declared once in its pydantic model (`--help` shows it)."""
    return model.model_fields[field].get_default(call_default_factory=True)


def choices(model: type, field: str) -> click.Choice:
    """A configuration's `Literal` values as the option's choices, declared once in its pydantic model."""
    return click.Choice(list(get_args(model.model_fields[field].annotation)))


def parse_assignments(values: tuple[str, ...], what: str) -> dict[str, Any]:
    """KEY=VALUE pairs; VALUE is read as JSON when it parses (numbers, booleans, lists), else kept as text."""
    options: dict[str, Any] = {}
    for item in values:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise click.BadParameter(f"expected KEY=VALUE, got {item!r}", param_hint=what)
        try:
            options[key] = untrusted_json(raw)
        except ValueError:  # not JSON, too deep, or an integer past Python's digit limit: the text itself
            options[key] = raw
    return options


def env_options(values: tuple[str, ...], envs: list[str]) -> dict[str, dict[str, Any]]:
    """`--env-option KEY=VALUE` applies to every env; `--env-option ENV:KEY=VALUE` to one."""
    per_env: dict[str, dict[str, Any]] = {env: {} for env in envs}
    for item in values:
        scope, colon, rest = item.partition(":")
        if colon and "=" not in scope:
            if scope not in per_env:
                raise click.BadParameter(f"{scope!r} is not one of the envs of this run: {', '.join(envs)}")
            per_env[scope].update(parse_assignments((rest,), "--env-option"))
        else:
            for env in envs:
                per_env[env].update(parse_assignments((item,), "--env-option"))
    return {env: opts for env, opts in per_env.items() if opts}


class PluginGroup(click.Group):
    """Adds the plugins' subcommands the first time the command list is needed."""

    _loaded = False

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            registry().plugin_manager.hook.icprl_register_commands(cli=self)

    def list_commands(self, ctx: click.Context) -> list[str]:
        self._load()
        return super().list_commands(ctx)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        self._load()
        return super().get_command(ctx, name)


@click.group(cls=PluginGroup)
@click.version_option(package_name="icprl")
def cli() -> None:
    """ICPRL: in-context physical RL benchmark for vision-language-model agents."""


@cli.command("list")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
def list_command(as_json: bool) -> None:
    """Installed environments, policies, world models, scoring strategies, executors and annotators."""
    listing = registry().describe()
    if as_json:
        click.echo(json.dumps(listing, indent=2))
        return
    for kind in KINDS:
        click.echo(f"{kind.replace('_', ' ')}:")
        for item in listing[kind] or [{"name": "(none)", "distribution": "", "version": ""}]:
            origin = f"  [{item['distribution']} {item['version']}]" if item["distribution"] else ""
            click.echo(f"  {item['name']}{origin}")
    if listing["broken"]:
        click.echo("broken plugins:")
        for item in listing["broken"]:
            click.echo(f"  {item['name']} [{item['distribution']} {item['version']}]: {item['error']}")


def _progress_printer():
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    progress = Progress(
        TextColumn("{task.description:<12}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("S.R. {task.fields[rate]}"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
    )
    tasks: dict[str, Any] = {}

    def update(record, counts) -> None:
        for env, (done, solved, total) in counts.items():
            rate = f"{100 * solved / done:5.1f}%" if done else "  –  "
            if env not in tasks:
                tasks[env] = progress.add_task(env, total=total, rate=rate)
            progress.update(tasks[env], completed=done, rate=rate)

    return progress, update


@cli.command()
@click.option("--env", "envs", multiple=True, help="Environment (repeatable). Default: every installed one.")
@click.option("--policy", default=default(AgentConfig, "policy"), show_default=True)
@click.option("--world-model", default=None, help="Score policy samples with this world model (PUCT search).")
@click.option("--strategy", default=None, help="Scoring strategy; 'auto' takes each env's default.")
@click.option("--split", default=default(BenchConfig, "split"), show_default=True)
@click.option("--tasks", type=click.IntRange(min=1), default=None, help="First N tasks of the split.")
@click.option("--attempts", type=click.IntRange(min=1), default=None, help="At most K attempts (default: the env's).")
@click.option("--runs", type=click.IntRange(min=1), default=default(BenchConfig, "runs"), show_default=True)
@click.option("--seed", type=int, default=default(BenchConfig, "seed"), show_default=True)
@click.option("--workers", type=click.IntRange(min=1), default=default(BenchConfig, "workers"), show_default=True)
@click.option("--executor", default=default(BenchConfig, "executor"), show_default=True)
@click.option("--executor-option", "executor_opts", multiple=True, help="KEY=VALUE for the executor's factory.")
@click.option("--batch-size", type=click.IntRange(min=1), default=default(BenchConfig, "batch_size"), show_default=True,
              help="Episodes per model call.")
@click.option("--out", type=click.Path(path_type=Path), default=None, help="Output folder (default: a new one in runs/).")
@click.option("--resume", is_flag=True, help="Continue the run in --out, skipping finished episodes.")
@click.option("--samples", type=click.IntRange(min=1), default=default(SearchConfig, "samples"), show_default=True,
              help="S policy samples.")
@click.option("--budget", type=click.IntRange(min=1), default=default(SearchConfig, "budget"), show_default=True,
              help="B search iterations.")
@click.option("--c-puct", type=click.FloatRange(min=0), default=default(SearchConfig, "c_puct"), show_default=True)
@click.option("--lambda-puct", type=click.FloatRange(0, 1), default=default(SearchConfig, "lambda_puct"), show_default=True)
@click.option("--neighbors", type=click.IntRange(min=0), default=default(SearchConfig, "neighbors"), show_default=True,
              help="J perturbed neighbors.")
@click.option("--temperatures", type=click.IntRange(min=1), default=default(SearchConfig, "temperatures"),
              show_default=True, help="K LCB passes.")
@click.option("--lambda-lcb", type=click.FloatRange(min=0), default=default(SearchConfig, "lambda_lcb"), show_default=True)
@click.option("--history-images", type=click.IntRange(min=0), default=default(AgentConfig, "history_images"),
              show_default=True)
@click.option("--env-option", "env_opts", multiple=True, help="KEY=VALUE for every env, or ENV:KEY=VALUE.")
@click.option("--policy-option", "policy_opts", multiple=True, help="KEY=VALUE for the policy factory.")
@click.option("--world-model-option", "wm_opts", multiple=True, help="KEY=VALUE for the world-model factory.")
@click.option("--model", type=click.Path(path_type=Path), default=None, help="Model path for model backends.")
def bench(**o: Any) -> None:
    """Benchmark one agent configuration; writes episodes.jsonl, summary.json, summary.md and a plot."""
    no_options = not o["envs"] and o["tasks"] is None
    if not o["envs"]:
        registry().check_lazy()  # the default run skips envs whose plugin is broken (`icprl list` shows why)
    envs = list(o["envs"]) or registry().names("environments")
    if not envs:
        raise click.ClickException("no environments installed (pip install icprl-envs-phyre, ...)")
    policy_options = parse_assignments(o["policy_opts"], "--policy-option")
    wm_options = parse_assignments(o["wm_opts"], "--world-model-option")
    if o["model"] is not None:
        policy_options.setdefault("model", str(o["model"]))
    try:
        config = BenchConfig(
            envs=envs,
            split=o["split"],
            tasks=DEFAULT_TASKS if no_options else o["tasks"],
            attempts=o["attempts"],
            runs=o["runs"],
            seed=o["seed"],
            workers=o["workers"],
            executor=o["executor"],
            executor_options=parse_assignments(o["executor_opts"], "--executor-option"),
            batch_size=o["batch_size"],
            env_options=env_options(o["env_opts"], envs),
            agent=AgentConfig(
                policy=o["policy"],
                policy_options=policy_options,
                world_model=o["world_model"],
                world_model_options=wm_options,
                strategy=o["strategy"],
                history_images=o["history_images"],
                search=SearchConfig(
                    samples=o["samples"],
                    budget=o["budget"],
                    c_puct=o["c_puct"],
                    lambda_puct=o["lambda_puct"],
                    neighbors=o["neighbors"],
                    temperatures=o["temperatures"],
                    lambda_lcb=o["lambda_lcb"],
                ),
            ),
        )
    except ValueError as exc:
        raise click.ClickException(str(exc).splitlines()[0]) from None
    out = o["out"] or default_out(config)
    if o["resume"] and o["out"] is None:
        raise click.ClickException("--resume needs --out FOLDER of the run to continue")
    progress, update = _progress_printer()
    try:
        with progress:
            summary = run_bench(config, out, resume=o["resume"], on_progress=update)
    except (BenchError, RegistryError, ExecutorError) as exc:
        raise click.ClickException(str(exc)) from None
    for env, s in summary.items():
        k = last_attempt(s["success_rate_at"])
        errors = f", {s['errors']} episodes failed with errors" if s.get("errors") else ""
        rates = f"S.R.@1 {100 * s['success_rate_at']['1']:.2f}%"
        if k > 1:
            rates += f"  S.R.@{k} {100 * s['success_rate_at'][str(k)]:.2f}%"
        click.echo(f"{env}: {rates}  ({s['episodes']} episodes, {s['runs']} runs{errors})")
    click.echo(time_split(summary))
    if spent := usage_line(summary):
        click.echo(spent)
    click.echo(f"results in {out}/ (episodes.jsonl, summary.json, summary.md, success_vs_attempts.png)")


def usage_line(summary: dict[str, Any]) -> str | None:
    """One line: the run's tokens, replayed responses and cost, or None when no model reported usage."""
    spent = total_usage(Usage.model_validate(s.get("usage") or {}) for s in summary.values()) or Usage()
    if not (spent.tokens_in or spent.tokens_out or spent.replayed):
        return None
    cost = f", cost ${spent.cost:.4f}" if spent.cost is not None else ""
    return (f"tokens: {spent.tokens_in:,} in ({spent.cached:,} cached), {spent.tokens_out:,} out; "
            f"{spent.replayed:,} responses replayed from the cache{cost}")


def time_split(summary: dict[str, Any]) -> str:
    """One line: the run's wall time and how the workers' time was spent."""
    total = {key: sum(s.get("timing", {}).get(key, 0.0) for s in summary.values())
             for key in ("worker_s", "simulate_s", "render_s", "model_s", "setup_s")}
    wall = max((s.get("timing", {}).get("wall_s", 0.0) for s in summary.values()), default=0.0)
    worker = total["worker_s"] or float("nan")
    other = worker - total["simulate_s"] - total["render_s"] - total["model_s"] - total["setup_s"]
    shares = ", ".join(f"{name} {100 * seconds / worker:.0f}%" for name, seconds in
                       (("simulate", total["simulate_s"]), ("render", total["render_s"]), ("model calls", total["model_s"]),
                        ("setup", total["setup_s"]), ("other", other)))
    return f"time: {wall:.1f} s wall, {total['worker_s']:.1f} s in workers: {shares}"


@cli.command()
@click.option("--env", "env_name", required=True)
@click.option("--task", "task_id", default=None, help="Task id (default: the first of the split).")
@click.option("--split", default="test", show_default=True)
@click.option("--annotated", is_flag=True, help="The annotated view (grid, ids) the model sees.")
@click.option("--run", "run_dir", type=click.Path(path_type=Path, exists=True), default=None,
              help="A finished bench folder: replay one of its attempts as an animated GIF of its keyframes.")
@click.option("--attempt", type=click.IntRange(min=1), default=1, show_default=True)
@click.option("--run-index", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--env-option", "env_opts", multiple=True)
@click.option("--out", type=click.Path(path_type=Path), required=True)
def show(env_name, task_id, split, annotated, run_dir, attempt, run_index, env_opts, out) -> None:
    """Render a task to PNG, or an attempt of a finished run to GIF."""
    from icprl_core.show import render_attempt_gif, render_task_png

    try:
        options = parse_assignments(env_opts, "--env-option")
        if run_dir is not None:
            written = render_attempt_gif(run_dir, env_name, task_id, attempt, run_index, options, out)
        else:
            written = render_task_png(env_name, task_id, split, annotated, options, out)
    except (RegistryError, KeyError, ValueError, FileNotFoundError) as exc:
        raise click.ClickException(str(exc).strip("'\"")) from None
    click.echo(f"wrote {written}")


@cli.command()
@click.argument("dirs", nargs=-1, required=True, type=click.Path(path_type=Path, exists=True, file_okay=False))
@click.option("--out", type=click.Path(path_type=Path), default=Path("."), show_default=True)
@click.option("--group-by", default=None, metavar="REGEX",
              help="Also S.R. per group of tasks: the first match in each task id (its first group), e.g. '^box\\d' "
                   "for Cut the Rope's boxes, '^[sml]/' for Kinetix's sizes, '^\\d+' for PHYRE's templates.")
def report(dirs, out, group_by) -> None:
    """Merge several bench runs into one table (report.md) and one plot (report.png)."""
    from icprl_core.report import merge_report

    try:
        table, plot = merge_report(list(dirs), out, group_by)
    except (FileNotFoundError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(table.read_text())
    click.echo(f"wrote {table} and {plot}")


@cli.command()
@click.option("--env", "envs", multiple=True, required=True, help="Environment (repeatable).")
@click.option("--split", default="train", show_default=True)
@click.option("--tasks", type=click.IntRange(min=1), default=None, help="First N tasks of the split per env.")
@click.option("--cap", type=click.IntRange(min=1), default=default(CurateConfig, "cap"), show_default=True,
              help="Most solving actions per task.")
@click.option("--solving", type=choices(CurateConfig, "solving"), metavar="KIND",
              default=default(CurateConfig, "solving"), show_default=True,
              help="recorded: solving actions from the recorded plays first (the paper's); sampled: from the "
              "enumeration or uniform samples only, drawn as the failures are; both: the recorded ones, then "
              "sampled ones up to the cap.")
@click.option("--samples", type=click.IntRange(min=1), default=None,
              help="Uniform samples tried per task for each label (default 400 solving, 200 failing).")
@click.option("--states", type=choices(CurateConfig, "states"), metavar="KIND",
              default=default(CurateConfig, "states"), show_default=True,
              help="initial: decide in each task's initial state (the paper's); solutions: also in every state a "
              "recorded solving play of a multi-step env passes through.")
@click.option("--continuation", type=choices(CurateConfig, "continuation"), metavar="KIND",
              default=default(CurateConfig, "continuation"), show_default=True,
              help="How a multi-step env's attempt goes on after the labelled action: kept (repeated), or "
              "lookahead (one more decision, the best next action of the enumerated space, kept).")
@click.option("--seed", type=int, default=default(CurateConfig, "seed"), show_default=True)
@click.option("--annotator", default=default(CurateConfig, "annotator"), show_default=True)
@click.option("--no-frames", is_flag=True, help="Keep no post-action keyframes (the paper's 'w/o 5 Frames' ablation).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True)
@click.option("--executor", default="local", show_default=True)
@click.option("--executor-option", "executor_opts", multiple=True, help="KEY=VALUE for the executor's factory.")
@click.option("--env-option", "env_opts", multiple=True, help="KEY=VALUE for every env, or ENV:KEY=VALUE.")
@click.option("--out", type=click.Path(path_type=Path), required=True)
@click.option("--resume", is_flag=True, help="Continue the dataset in --out (same configuration), skipping finished tasks.")
def curate(envs, split, tasks, cap, solving, samples, states, continuation, seed, annotator, no_frames, workers,
           executor, executor_opts, env_opts, out, resume) -> None:
    """Curate a balanced world-model dataset (solving and diverse failing actions, keyframes, annotations)."""
    from rich.console import Console
    from rich.progress import Progress

    from icprl_core.curate import curate as run_curate

    config = CurateConfig(envs=list(envs), split=split, tasks=tasks, cap=cap, solving=solving, samples=samples,
                          states=states, continuation=continuation, seed=seed, annotator=annotator,
                          frames=not no_frames,
                          env_options=env_options(env_opts, list(envs)))
    progress = Progress(console=Console(stderr=True))
    bar = progress.add_task("curating", total=None)

    def update(env_name, task_id, done, total):
        progress.start()  # on the first finished task: a run that cannot start prints its one error line alone
        progress.update(bar, completed=done, total=total, description=f"{env_name} {task_id}")

    try:
        counts = run_curate(config, out, workers=workers, resume=resume, on_task=update, executor=executor,
                            executor_options=parse_assignments(executor_opts, "--executor-option"))
    except (RegistryError, ValueError, KeyError, ExecutorError) as exc:
        raise click.ClickException(str(exc).strip("'\"")) from None
    finally:
        progress.stop()
    click.echo(f"{counts['tasks']} tasks: {counts['positives']} solving and {counts['negatives']} failing examples in {out}/")


@cli.command("train-wm")
@click.option("--backend", default="torch", show_default=True, help="A world model whose plugin ships a trainer.")
@click.option("--data", type=click.Path(path_type=Path, exists=True, file_okay=False), required=True)
@click.option("--out", type=click.Path(path_type=Path), required=True)
@click.option("--option", "options", multiple=True, help="KEY=VALUE for the trainer (epochs, lr, seed, ...).")
def train_wm(backend, data, out, options) -> None:
    """Train a world model on a curated dataset; saves safetensors weights and a model card."""
    component = registry().get("world_models", backend)
    trainer = component.meta.get("trainer")
    if trainer is None:
        with_trainer = [n for n in registry().names("world_models") if registry().get("world_models", n).meta.get("trainer")]
        raise click.ClickException(
            f"world model {backend!r} has no trainer; choose from: {', '.join(with_trainer) or 'none installed'}"
        )
    try:
        figures = trainer(data=data, out=out, **parse_assignments(options, "--option"))
    except ValidationError as exc:  # an option the trainer's config refuses
        raise click.ClickException(first_error(exc)) from None
    except (ValueError, FileNotFoundError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(json.dumps(figures, indent=2))


def main() -> None:
    try:
        cli()
    except RegistryError as exc:  # e.g. two plugins registering one name
        click.echo(f"Error: {exc}", err=True)
        sys.exit(1)
