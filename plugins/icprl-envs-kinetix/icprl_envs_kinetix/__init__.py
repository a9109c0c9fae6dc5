"""Kinetix-style rigid-body control environment for ICPRL."""

from icprl_core.gym_ids import register_gym_id

GYM_ID = "icprl/Kinetix-v0"
ENTRY_POINT = "icprl_envs_kinetix.env:KinetixEnv"

register_gym_id(GYM_ID, ENTRY_POINT)
