"""The `icprl` plugin of this distribution: registers `phyre` and `iphyre` (imported only when built)."""

from icprl_core import hookimpl
from icprl_core.plugins import lazy

from icprl_envs_phyre import GYM_IDS


@hookimpl
def icprl_register_environments(register):
    register("phyre", lazy(GYM_IDS["icprl/PHYRE-v0"]), gym_id="icprl/PHYRE-v0")
    register("iphyre", lazy(GYM_IDS["icprl/IPHYRE-v0"]), gym_id="icprl/IPHYRE-v0")
