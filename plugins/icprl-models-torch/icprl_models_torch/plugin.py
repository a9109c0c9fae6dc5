"""The `icprl` plugin of this distribution: world model `torch`, trained by `icprl train-wm --backend torch`."""

from icprl_core import hookimpl
from icprl_core.plugins import lazy


@hookimpl
def icprl_register_world_models(register):
    register(
        "torch",
        lazy("icprl_models_torch.world_model:TorchWorldModel"),
        trainer=lazy("icprl_models_torch.train:train_world_model"),
    )
