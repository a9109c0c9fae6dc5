"""Registers the `openai` policy and world model and the `icprl serve` command. Imports nothing heavy: the backends
load on first use, and the server's transformers stack only when `serve` runs."""

from icprl_core import hookimpl
from icprl_core.plugins import lazy


@hookimpl
def icprl_register_policies(register):
    register("openai", lazy("icprl_models_openai.policy:OpenAIPolicy"))


@hookimpl
def icprl_register_world_models(register):
    register("openai", lazy("icprl_models_openai.world_model:OpenAIWorldModel"))


@hookimpl
def icprl_register_commands(cli):
    from icprl_models_openai.command import serve

    cli.add_command(serve)
