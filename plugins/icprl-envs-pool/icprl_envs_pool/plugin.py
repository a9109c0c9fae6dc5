"""The `icprl` plugin of this distribution: registers `pooltool` (imported only when built)."""

from icprl_core import hookimpl
from icprl_core.plugins import lazy

from icprl_envs_pool import ENTRY_POINT, GYM_ID


@hookimpl
def icprl_register_environments(register):
    register("pooltool", lazy(ENTRY_POINT), gym_id=GYM_ID)
