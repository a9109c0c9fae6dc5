"""Registers the transformers backends and the `train-policy` and `sft-data` commands; torch loads only when one is
built or run."""

from __future__ import annotations

from icprl_core import hookimpl
from icprl_core.plugins import lazy


@hookimpl
def icprl_register_policies(register):
    register("hf", lazy("icprl_models_hf.policy:HFPolicy"))


@hookimpl
def icprl_register_world_models(register):
    register("hf", lazy("icprl_models_hf.world_model:HFWorldModel"),
             trainer=lazy("icprl_models_hf.wm_training:train_world_model"))


@hookimpl
def icprl_register_commands(cli):
    from icprl_models_hf.cli import sft_data_command, train_policy_command

    cli.add_command(train_policy_command)
    cli.add_command(sft_data_command)
