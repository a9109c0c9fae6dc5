"""The `icprl` plugin of this distribution: registers `kinetix` (imported only when built)."""

from icprl_core import hookimpl
from icprl_core.plugins import lazy

from icprl_envs_kinetix import ENTRY_POINT, GYM_ID


@hookimpl
def icprl_register_environments(register):
    register("kinetix", lazy(ENTRY_POINT), gym_id=GYM_ID)
