"""Cut-the-Rope-style rope puzzle environment for ICPRL."""

from icprl_core.gym_ids import register_gym_id

GYM_ID = "icprl/CutTheRope-v0"
ENTRY_POINT = "icprl_envs_cutrope.env:CutRopeEnv"

register_gym_id(GYM_ID, ENTRY_POINT)
