"""The `icprl` plugin of this distribution: world model `torch`, trained by `icprl train-wm --backend torch`, and the
policy `torch`, which ranks an env's actions with such a checkpoint."""

from icprl_core import hookimpl
from icprl_core.plugins import lazy


@hookimpl
def icprl_register_policies(register):
    register("torch", lazy("icprl_models_torch.policy:TorchPolicy"),
             fingerprint=lazy("icprl_models_torch.policy:digest"))


@hookimpl
def icprl_register_world_models(register):
    register(
        "torch",
        lazy("icprl_models_torch.world_model:shared"),
        trainer=lazy("icprl_models_torch.train:train_world_model"),
        fingerprint=lazy("icprl_models_torch.world_model:digest"),
    )
