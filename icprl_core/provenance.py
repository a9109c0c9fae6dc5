"""What a run's or a curation's components were when it began, so that `--resume` never mixes two setups' output.

A run's config names its components and the options it was given; the same names can mean other things later: a
plugin upgraded, an option's default changed, a checkpoint retrained under the same name. `provenance.json` records,
for each env, the policy, the world model and a named scoring strategy of a run (each env and the annotator of a
curation): the distribution and version that registered it, its options with the factory's defaults filled in, and,
where the plugin registered a `fingerprint` (`register(name, factory, fingerprint=f)`, `f(**options) -> str`), what
those options resolve to (the torch plugin: a digest of the checkpoint's weights, configs and routes). A run or a
curation continued with anything of it changed is refused in one line naming it.
"""

from __future__ import annotations

import inspect
import json
import re
from pathlib import Path
from typing import Any

from icprl_core.plugins import SINGULAR, Component, lazy, registry
from icprl_core.results import atomic_write
from icprl_core.validation import one_line, untrusted_json

PROVENANCE = "provenance.json"


def run_components(config: Any) -> list[tuple[str, str, dict[str, Any]]]:
    """(kind, name, options given) of every component a run of `config` (a BenchConfig) builds."""
    agent = config.agent
    parts = [("environments", env, config.env_options.get(env, {})) for env in config.envs]
    parts.append(("policies", agent.policy, agent.policy_options))
    if agent.world_model:
        parts.append(("world_models", agent.world_model, agent.world_model_options))
        if agent.strategy not in (None, "auto"):
            parts.append(("scoring_strategies", agent.strategy, {}))
    return parts


def describe(component: Component, options: dict[str, Any]) -> dict[str, Any]:
    """A component's entry in provenance.json."""
    factory = component.factory.resolve() if isinstance(component.factory, lazy) else component.factory
    entry: dict[str, Any] = {"distribution": component.distribution, "version": component.version,
                             "options": _plain({**defaults(factory), **options})}
    fingerprint = component.meta.get("fingerprint")
    if fingerprint is not None:
        entry["fingerprint"] = str(fingerprint(**options))
    return entry


def defaults(factory: Any) -> dict[str, Any]:
    """The keyword defaults of a factory (a class: its constructor's), {} where it has no signature to read."""
    try:
        parameters = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return {}
    return {p.name: p.default for p in parameters
            if p.default is not inspect.Parameter.empty and p.kind is not inspect.Parameter.VAR_KEYWORD}


def record(parts: list[tuple[str, str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """`{"<kind>:<name>": entry}` for each (kind, name, options given) of `parts`."""
    reg = registry()
    return {f"{kind}:{name}": describe(reg.get(kind, name), options) for kind, name, options in parts}


def write(out: Path, record: dict[str, dict[str, Any]]) -> None:
    atomic_write(Path(out) / PROVENANCE, json.dumps(record, indent=2, sort_keys=True) + "\n")


def read(out: Path) -> dict[str, dict[str, Any]] | None:
    """The run's recorded components; None for a run begun before they were recorded. ValueError if unreadable."""
    path = Path(out) / PROVENANCE
    if not path.exists():
        return None
    record = untrusted_json(path.read_bytes())
    if not isinstance(record, dict) or not all(isinstance(v, dict) for v in record.values()):
        raise ValueError(f"{path}: not a record of components")
    return record


def refusal(out: Path, now: dict[str, dict[str, Any]], holds: str, instead: str) -> str | None:
    """The one line that refuses to continue `out` with components other than those it recorded, or None (also where
    it recorded none: a folder begun before they were recorded). `holds` names its output ("records"), `instead` what
    to do."""
    try:
        saved = read(out)
    except ValueError as exc:
        return f"{Path(out) / PROVENANCE}: unreadable ({one_line(exc)})"
    found = [] if saved is None else changes(saved, now)
    if not found:
        return None
    return (f"--resume: {out} began with other components ({'; '.join(found)}); its {holds} would come from two "
            f"setups: {instead}")


def changes(saved: dict[str, dict[str, Any]], now: dict[str, dict[str, Any]]) -> list[str]:
    """What differs between a run's recorded components and today's, one phrase each ([] when nothing does)."""
    found = []
    for key in sorted(set(saved) | set(now)):
        kind, _, name = key.partition(":")
        label = f"{SINGULAR.get(kind, kind)} {name}"
        old, new = saved.get(key), now.get(key)
        if old is None or new is None:
            found.append(f"{label} {'added' if old is None else 'gone'}")
            continue
        if (old.get("distribution"), old.get("version")) != (new.get("distribution"), new.get("version")):
            found.append(f"{label}: {old.get('distribution')} {old.get('version')} -> "
                         f"{new.get('distribution')} {new.get('version')}")
        old_options, new_options = old.get("options", {}), new.get("options", {})
        for option in sorted(set(old_options) | set(new_options)):
            if old_options.get(option, "(none)") != new_options.get(option, "(none)"):
                found.append(f"{label}: {option} {json.dumps(old_options.get(option, '(none)'))} -> "
                             f"{json.dumps(new_options.get(option, '(none)'))}")
        if old.get("fingerprint") != new.get("fingerprint"):
            found.append(f"{label}: what its options resolve to changed ({_short(old)} -> {_short(new)})")
    return found


def _short(entry: dict[str, Any]) -> str:
    return str(entry.get("fingerprint", "none"))[:12]


def _plain(value: Any) -> Any:
    """`value` as JSON reads it back (a default JSON cannot hold becomes its repr, less any memory address), so saved
    and fresh entries compare alike."""
    return json.loads(json.dumps(value, default=lambda v: re.sub(r" at 0x[0-9a-fA-F]+", "", repr(v))))
