"""ICPRL core: protocols, plugin registry, episode runner, PUCT search, metrics and the `icprl` command."""

import pluggy

from icprl_core.answers import json_object
from icprl_core.env import PhysicsEnv, StepOutcome
from icprl_core.models import Action, BenchmarkProtocol, Observation, PromptPieces
from icprl_core.protocols import InvalidAction
from icprl_core.tasks import TaskIndex, UnknownSplit, UnknownTask

__version__ = "0.1.0"

hookimpl = pluggy.HookimplMarker("icprl")


def make(name: str, **options):
    """A ready environment by its registered name: `make("phyre", task_file=...)`."""
    from icprl_core.plugins import registry

    return registry().make_environment(name, **options)


__all__ = [
    "Action",
    "BenchmarkProtocol",
    "InvalidAction",
    "Observation",
    "PhysicsEnv",
    "PromptPieces",
    "StepOutcome",
    "TaskIndex",
    "UnknownSplit",
    "UnknownTask",
    "hookimpl",
    "json_object",
    "make",
]
