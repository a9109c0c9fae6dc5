"""Pooltool-style 9-ball environment for ICPRL."""

from icprl_core.gym_ids import register_gym_id

GYM_ID = "icprl/Pooltool-v0"
ENTRY_POINT = "icprl_envs_pool.env:PoolEnv"

register_gym_id(GYM_ID, ENTRY_POINT)
