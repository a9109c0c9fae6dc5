"""Plugin loading: every installed `icprl` entry point, the core's own built-ins included, through one path.

`ICPRL_DISABLE_PLUGINS=a,b` blocks entry points by name. A plugin that fails to import, or whose hook raises, is kept
as broken with its error and does not stop the others.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
import os
import traceback
from dataclasses import dataclass, field
from typing import Any, Callable

import pluggy
from pydantic import ValidationError

from icprl_core import hookspecs
from icprl_core.validation import first_error

GROUP = "icprl"
DISABLE_ENV = "ICPRL_DISABLE_PLUGINS"
KINDS = ("environments", "policies", "world_models", "scoring_strategies", "executors", "annotators")
SINGULAR = {
    "environments": "environment",
    "policies": "policy",
    "world_models": "world model",
    "scoring_strategies": "scoring strategy",
    "executors": "executor",
    "annotators": "annotator",
}


class RegistryError(Exception):
    """A plugin registered something badly, or a user asked for a name nobody registered."""


@dataclass(frozen=True)
class Component:
    """One registered thing: its name, how to build it, and which distribution provided it."""

    kind: str
    name: str
    factory: Callable[..., Any]
    plugin: str
    distribution: str
    version: str
    meta: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "distribution": self.distribution, "version": self.version, "plugin": self.plugin}


@dataclass(frozen=True)
class BrokenPlugin:
    name: str
    distribution: str
    version: str
    error: str

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "distribution": self.distribution, "version": self.version, "error": self.error}


class Registry:
    """What the installed plugins registered, by kind and name."""

    def __init__(self) -> None:
        self.components: dict[str, dict[str, Component]] = {kind: {} for kind in KINDS}
        self.broken: list[BrokenPlugin] = []
        self.plugin_manager = pluggy.PluginManager(GROUP)
        self.plugin_manager.add_hookspecs(hookspecs)
        self._origin: dict[str, tuple[str, str]] = {}

    # ---- loading ------------------------------------------------------------------------------------------------
    def load_entry_points(self) -> None:
        disabled = {n.strip() for n in os.environ.get(DISABLE_ENV, "").split(",") if n.strip()}
        seen: set[tuple[str, str]] = set()
        for ep in importlib.metadata.entry_points(group=GROUP):
            meta = ep.dist.metadata if ep.dist else {}  # parsed once: `dist.name` and `dist.version` each parse it
            dist_name, dist_version = meta.get("Name", "?"), meta.get("Version", "?")
            if ep.name in disabled or (ep.name, dist_name) in seen:
                continue
            seen.add((ep.name, dist_name))
            try:
                plugin = ep.load()
            except Exception as exc:  # any import error of a third-party plugin is reported, not raised
                self.broken.append(BrokenPlugin(ep.name, dist_name, dist_version, _one_line(exc)))
                continue
            self.add_plugin(plugin, ep.name, dist_name, dist_version)
        for kind in KINDS:
            self._collect(kind)

    def add_plugin(self, plugin: Any, name: str, distribution: str, version: str) -> None:
        """Register a plugin object (module or class instance) under an entry-point name."""
        if self.plugin_manager.has_plugin(name):
            other = self._origin[name][0]
            raise RegistryError(f"two plugins are named {name!r}: from {other} and from {distribution}")
        self.plugin_manager.register(plugin, name=name)
        self._origin[name] = (distribution, version)

    def register_plugin(self, plugin: Any, name: str, distribution: str = "(in-process)", version: str = "") -> None:
        """Add a plugin object from code, as if an installed entry point named `name` had loaded it (for scripts
        and notebooks that define components without packaging them)."""
        self.add_plugin(plugin, name, distribution, version)
        for kind in KINDS:
            self._collect(kind, only=name)

    def _collect(self, kind: str, only: str | None = None) -> None:
        hook = getattr(self.plugin_manager.hook, f"icprl_register_{kind}")
        for impl in reversed(hook.get_hookimpls()):  # registration order
            if only is not None and impl.plugin_name != only:
                continue
            distribution, version = self._origin.get(impl.plugin_name, ("?", "?"))
            register = functools.partial(self._register, kind, impl.plugin_name, distribution, version)
            try:
                impl.function(register=register)
            except RegistryError:
                raise
            except Exception as exc:
                self.broken.append(BrokenPlugin(impl.plugin_name, distribution, version, _one_line(exc)))

    def _register(
        self, kind: str, plugin: str, distribution: str, version: str, name: str, factory: Callable, **meta: Any
    ) -> None:
        if not isinstance(name, str) or not name:
            raise RegistryError(f"plugin {plugin} ({distribution}) registered a {SINGULAR[kind]} without a name")
        existing = self.components[kind].get(name)
        if existing is not None:
            raise RegistryError(
                f"{SINGULAR[kind]} {name!r} is registered twice: by {existing.distribution} "
                f"(plugin {existing.plugin}) and by {distribution} (plugin {plugin})"
            )
        self.components[kind][name] = Component(kind, name, factory, plugin, distribution, version, dict(meta))
        if kind == "environments" and meta.get("gym_id"):
            from icprl_core.gym_ids import register_gym_id

            register_gym_id(meta["gym_id"], factory.target if isinstance(factory, lazy) else factory)

    # ---- lookup -------------------------------------------------------------------------------------------------
    def names(self, kind: str) -> list[str]:
        return sorted(self.components[kind])

    def get(self, kind: str, name: str) -> Component:
        try:
            return self.components[kind][name]
        except KeyError:
            self.check_lazy()
            choices = ", ".join(self.names(kind)) or "none installed"
            broken = "; ".join(f"{b.name} ({b.distribution} {b.version}): {b.error}" for b in self.broken)
            failed = f" (installed plugins that failed to load: {broken})" if broken else ""
            raise RegistryError(f"unknown {SINGULAR[kind]} {name!r}; choose from: {choices}{failed}") from None

    def build(self, kind: str, name: str, **options: Any) -> Any:
        component = self.get(kind, name)
        try:
            return component.factory(**options)
        except TypeError as exc:
            raise RegistryError(f"{SINGULAR[kind]} {name!r}: bad options {sorted(options)}: {exc}") from None
        except (ValueError, FileNotFoundError) as exc:  # the factory refused an option's value (pydantic included)
            raise RegistryError(f"{SINGULAR[kind]} {name!r}: {_one_line(exc)}") from exc

    def make_environment(self, name: str, **options: Any) -> Any:
        return self.build("environments", name, **options)

    def check_lazy(self) -> None:
        """Import every lazily registered component; one that fails moves to `broken` with its error."""
        for kind in KINDS:
            for name, component in list(self.components[kind].items()):
                if isinstance(component.factory, lazy):
                    try:
                        component.factory.resolve()
                    except Exception as exc:
                        del self.components[kind][name]
                        self.broken.append(
                            BrokenPlugin(component.plugin, component.distribution, component.version,
                                         f"{SINGULAR[kind]} {name!r}: {_one_line(exc)}")
                        )

    def describe(self) -> dict[str, Any]:
        self.check_lazy()
        listing: dict[str, Any] = {
            kind: [c.describe() for _, c in sorted(self.components[kind].items())] for kind in KINDS
        }
        listing["broken"] = [b.describe() for b in self.broken]
        return listing


class lazy:
    """A factory named by "module:attribute", imported on first use, so that `icprl list` stays fast and a
    heavy dependency is only loaded when the component is built."""

    def __init__(self, target: str) -> None:
        module, _, attribute = target.partition(":")
        if not module or not attribute:
            raise RegistryError(f"lazy factory needs 'module:attribute', got {target!r}")
        self.target = target

    def resolve(self) -> Callable[..., Any]:
        module, _, attribute = self.target.partition(":")
        obj: Any = importlib.import_module(module)
        for part in attribute.split("."):
            obj = getattr(obj, part)
        return obj

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.resolve()(*args, **kwargs)

    def __repr__(self) -> str:
        return f"lazy({self.target!r})"


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, ValidationError):  # a component's options refused: pydantic's own text spans lines
        return first_error(exc)
    last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" (at {last.filename}:{last.lineno})" if last else ""
    return f"{type(exc).__name__}: {exc}{where}"


@functools.lru_cache(maxsize=1)
def registry() -> Registry:
    """The process-wide registry of installed plugins, loaded on first use."""
    reg = Registry()
    reg.load_entry_points()
    return reg
