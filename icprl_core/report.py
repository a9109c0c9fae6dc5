"""Reports derived from results: `summary.json`, a Markdown table shaped like the paper's Table 3, and the
success-vs-attempts plot. `icprl report` merges the summaries of several runs (one agent configuration each)."""

from __future__ import annotations

import io
import json
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

from icprl_core.metrics import EnvSummary, last_attempt, summarize_env
from icprl_core.models import Usage
from icprl_core.paper import COLUMNS, METRIC, PAPER_MOCK, TABLE3
from icprl_core.results import CONFIG, EPISODES, ResultsFile, atomic_write

SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"
PLOT = "success_vs_attempts.png"


def _named(s: dict[str, Any], role: str) -> str:
    """A model's name, with the `model` option the run gave it in brackets (`openai[gpt-4o]`, `torch[all]`)."""
    models = s.get("models") or {}
    return s[role] + (f"[{models[role]}]" if role in models else "")


def policy_label(s: dict[str, Any]) -> str:
    return _named(s, "policy")


def world_model_label(s: dict[str, Any]) -> str:
    """`torch[all] (lcb)`, or "–" for a policy-only agent."""
    return f"{_named(s, 'world_model')} ({s.get('strategy') or 'auto'})" if s.get("world_model") else "–"


def agent_label(summary: EnvSummary | dict[str, Any]) -> str:
    s = summary if isinstance(summary, dict) else summary.model_dump()
    return policy_label(s) + (f" + {world_model_label(s)}" if s.get("world_model") else "")


def write_summary(out: Path, summaries: dict[str, EnvSummary], plot: bool = True) -> None:
    """summary.json and summary.md, and the plot unless `plot` is false (the run's interim summaries: drawing it is
    the slow part)."""
    data = {env: s.model_dump() for env, s in summaries.items()}
    atomic_write(out / SUMMARY_JSON, json.dumps(data, indent=2) + "\n")
    atomic_write(out / SUMMARY_MD, markdown_table([data]))
    if plot:
        atomic_write(out / PLOT, plot_png([data]))


def load_summary(directory: Path) -> dict[str, Any]:
    path = Path(directory) / SUMMARY_JSON
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{directory}: no {SUMMARY_JSON} (is this a finished `icprl bench` folder?)") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON: {exc}") from None
    for env, s in data.items():
        EnvSummary.model_validate(s)  # a clear error for a foreign or hand-edited file
    return data


def given_options(directory: Path) -> dict[str, dict[str, str]]:
    """The options other than `model` that a run gave its policy and its world model, from its config.json (none
    where it has none, or none that reads)."""
    try:
        agent = json.loads((Path(directory) / CONFIG).read_text())["agent"]
        return {role: {key: str(value) for key, value in sorted(agent[f"{role}_options"].items()) if key != "model"}
                for role in ("policy", "world_model")}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def distinguish(runs: list[dict[str, Any]], options: list[dict[str, dict[str, str]]]) -> list[dict[str, Any]]:
    """The runs' summaries, where two or more would read as one agent with the options (`given_options`, one per
    run) in which they differ added to their models' names (`torch[all; repel=0]` beside `torch[all]`), so that no
    row of a merged report hides that its runs were set apart."""
    alike: dict[str, list[int]] = defaultdict(list)
    for i, run in enumerate(runs):
        alike[agent_label(next(iter(run.values())))].append(i)
    out = [{env: dict(s) for env, s in run.items()} for run in runs]
    for group in (g for g in alike.values() if len(g) > 1):
        for role in ("policy", "world_model"):
            given = [options[i].get(role, {}) for i in group]
            differ = sorted(k for k in set().union(*given) if len({g.get(k) for g in given}) > 1)
            for i, chosen in zip(group, given):
                extra = [f"{k}={chosen[k]}" for k in differ if k in chosen]
                if not extra:
                    continue
                for s in out[i].values():
                    named = s.get("models", {}).get(role)
                    s["models"] = {**s.get("models", {}), role: "; ".join(([named] if named else []) + extra)}
    return out


def _columns(runs: list[dict[str, Any]]) -> list[tuple[str, int]]:
    """(env, k) columns: attempt 1 and the last attempt of each env, as Table 3 shows them."""
    envs: dict[str, int] = {}
    for run in runs:
        for env, s in run.items():
            envs[env] = max(envs.get(env, 1), max(int(k) for k in s["success_rate_at"]))
    return [(env, k) for env, last in sorted(envs.items()) for k in sorted({1, last})]


def rate_cell(s: dict[str, Any] | None, k: int) -> str:
    """S.R. at attempt k of a summary, ± the runs' standard deviation where there are several runs."""
    if s is None or str(k) not in s["success_rate_at"]:
        return "–"
    mean, std = s["success_rate_at"][str(k)], s["success_rate_at_std"].get(str(k))
    return f"{100 * mean:.2f}%" + (f" ± {100 * std:.2f}" if std is not None else "")


def markdown_table(runs: list[dict[str, Any]], paper_mock: bool = True) -> str:
    """One row per agent configuration, S.R. at attempt 1 and at the last attempt per env; Avg. Att. below."""
    columns = _columns(runs)
    header = "| Policy | World model | " + " | ".join(f"{env} Att. {k}" for env, k in columns) + " |"
    lines = [header, "|" + "---|" * (2 + len(columns))]
    if paper_mock and any(env in PAPER_MOCK for env, _ in columns):
        cells = [f"{PAPER_MOCK[env][k]:.2f}%" if k in PAPER_MOCK.get(env, {}) else "–" for env, k in columns]
        lines.append("| MOCK (paper) | – | " + " | ".join(cells) + " |")
    for run in runs:
        any_summary = next(iter(run.values()))
        cells = [rate_cell(run.get(env), k) for env, k in columns]
        lines.append(f"| {policy_label(any_summary)} | {world_model_label(any_summary)} | " + " | ".join(cells) + " |")
    lines += ["", "| Agent | Env | Episodes | Runs | Avg. Att. | AUCCESS | Errors |", "|---|---|---|---|---|---|---|"]
    for run in runs:
        for env, s in sorted(run.items()):
            avg = f"{s['avg_attempts']:.2f}" if s["avg_attempts"] is not None else "–"
            auc = f"{100 * s['auccess']:.2f}%" if s["auccess"] is not None else "–"
            lines.append(
                f"| {agent_label(s)} | {env} | {s['episodes']} | {s['runs']} | {avg} | {auc} | {s.get('errors', 0)} |"
            )
    return "\n".join(lines + usage_table(runs)) + "\n"


def paper_table(envs: list[str]) -> list[str]:
    """The paper's reported rows (Table 3) for the envs given, in its columns (lines of a Markdown table; none when
    no env given is in the table)."""
    columns = [(env, k) for env, k in COLUMNS if env in envs]
    if not columns:
        return []
    lines = ["", f"The paper's Table 3, as reported: {METRIC}.", "",
             "| # | Policy | World model | " + " | ".join(f"{env} Att. {k}" for env, k in columns) + " |",
             "|" + "---|" * (3 + len(columns))]
    for row in TABLE3:
        cells = [f"{row.rates(env)[k]:.2f}%" for env, k in columns]
        lines.append(f"| {row.row:02d} | {row.policy} | {row.world_model or '–'} | " + " | ".join(cells) + " |")
    return lines


def usage_table(runs: list[dict[str, Any]]) -> list[str]:
    """Tokens and cost per agent and env (the lines of a Markdown table), none when no model reported usage."""
    rows = [(s, Usage.model_validate(s.get("usage") or {}), env) for run in runs for env, s in sorted(run.items())]
    if not any(u.tokens_in or u.tokens_out or u.replayed for _, u, _ in rows):
        return []
    lines = ["", "| Agent | Env | Tokens in | Cached in | Tokens out | Replayed responses | Cost (USD) |",
             "|---|---|---|---|---|---|---|"]
    for s, u, env in rows:
        cost = f"{u.cost:.4f}" if u.cost is not None else "–"
        lines.append(f"| {agent_label(s)} | {env} | {u.tokens_in:,} | {u.cached:,} | {u.tokens_out:,} | {u.replayed:,} "
                     f"| {cost} |")
    return lines


def _y_top(values: list[float]) -> float:
    """A sane top for a percent axis: above the highest mean + std with some room, at least 10 %, at most 100 %."""
    import math

    highest = max(values, default=0.0)
    return float(min(100.0, max(10.0, 10.0 * math.ceil(highest * 1.1 / 10.0))))


def plot_png(runs: list[dict[str, Any]]) -> bytes:
    """Success rate (%) vs attempts: one panel per multi-attempt env with a curve per agent configuration, and one
    panel of bars for the one-attempt envs (Kinetix, Angry Birds, Cut the Rope: a curve would be a single dot), a bar
    per env and agent with the std over runs as error bars. Every y axis runs from 0 % to a top fitted to the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def last_k(s: dict[str, Any]) -> int:
        return max(int(k) for k in s["success_rate_at"])

    def point(s: dict[str, Any], k: int) -> tuple[float, float]:
        return 100 * s["success_rate_at"][str(k)], 100 * (s["success_rate_at_std"].get(str(k)) or 0.0)

    envs = sorted({env for run in runs for env in run})
    single = [env for env in envs if all(last_k(run[env]) == 1 for run in runs if env in run)]
    curves = [env for env in envs if env not in single]
    panels = len(curves) + (1 if single else 0)
    cols = min(3, max(1, panels))
    rows = (panels + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    labels = list(dict.fromkeys(agent_label(s) for run in runs for s in run.values()))
    color = {label: colors[i % len(colors)] for i, label in enumerate(labels)}
    flat = list(axes.flat)
    for ax, env in zip(flat, curves):
        tops = []
        for run in runs:
            if env not in run:
                continue
            s = run[env]
            ks = list(range(1, last_k(s) + 1))
            ys, errs = zip(*(point(s, k) for k in ks))
            tops += [y + e for y, e in zip(ys, errs)]
            ax.errorbar(ks, ys, yerr=errs, marker="o", ms=3, capsize=2, label=agent_label(s),
                        color=color[agent_label(s)])
        ax.set_title(env)
        ax.set_xlabel("attempts")
        ax.set_ylim(0, _y_top(tops))
    if single:
        ax = flat[len(curves)]
        width = 0.8 / max(1, len(runs))
        tops = []
        for i, run in enumerate(runs):
            xs, ys, errs = [], [], []
            for x, env in enumerate(single):
                if env in run:
                    y, e = point(run[env], 1)
                    xs.append(x + (i - (len(runs) - 1) / 2) * width)
                    ys.append(y)
                    errs.append(e)
            if xs:
                label = agent_label(next(iter(run.values())))
                ax.bar(xs, ys, width=width, yerr=errs, capsize=3, label=label, color=color[label])
                tops += [y + e for y, e in zip(ys, errs)]
        ax.set_xticks(range(len(single)), single)
        ax.set_title("one-attempt envs")
        ax.set_xlabel("S.R. of the single attempt")
        ax.set_ylim(0, _y_top(tops))
    for ax in flat[:panels]:
        ax.set_ylabel("success rate (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in flat[panels:]:
        ax.axis("off")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return buffer.getvalue()


def group_table(directories: list[Path], runs: list[dict[str, Any]], pattern: str) -> str:
    """S.R. per group of tasks (Cut the Rope's boxes, Kinetix's sizes, PHYRE's templates), computed from each run's
    `episodes.jsonl` (`runs`: their summaries, for the agents' labels): a task's group is the first match of `pattern`
    in its id (its first group, if it has one)."""
    try:
        regex = re.compile(pattern)
    except re.error as exc:
        raise ValueError(f"--group-by {pattern!r} is not a regular expression: {exc}") from None
    lines = ["| Agent | Env | Group | Episodes | S.R.@1 | S.R.@K |", "|---|---|---|---|---|---|"]
    for directory, summary in zip(directories, runs):
        groups: dict[tuple[str, str], list[Any]] = defaultdict(list)
        for record in ResultsFile(Path(directory) / EPISODES).load():
            found = regex.search(record.task_id)
            if found:
                groups[(record.env, found.group(1) if regex.groups else found.group(0))].append(record)
        if not groups:
            raise ValueError(f"{directory}: no task id matches --group-by {pattern!r}")
        for (env, group), records in sorted(groups.items()):
            s = summarize_env(records).model_dump()
            s["models"] = summary.get(env, {}).get("models", {})
            k = last_attempt(s["success_rate_at"])
            lines.append(f"| {agent_label(s)} | {env} | {group} | {len(records)} | {rate_cell(s, 1)} | "
                         f"{rate_cell(s, k) if k > 1 else '–'} |")
    return "\n".join(lines) + "\n"


def merge_report(directories: list[Path], out: Path, group_by: str | None = None) -> tuple[Path, Path]:
    """Merge several runs into one table (and, with `group_by`, one per group of tasks) and one plot; returns their
    paths."""
    runs = distinguish([load_summary(d) for d in directories], [given_options(d) for d in directories])
    text = markdown_table(runs) + (f"\n{group_table(directories, runs, group_by)}" if group_by else "")
    paper = paper_table(sorted({env for run in runs for env in run}))
    text += "\n".join(paper) + "\n" if paper else ""
    out.mkdir(parents=True, exist_ok=True)
    table, plot = out / "report.md", out / "report.png"
    atomic_write(table, text)
    atomic_write(plot, plot_png(runs))
    return table, plot
