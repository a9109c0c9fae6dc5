"""Angry-Birds-style slingshot environment for ICPRL."""

from icprl_core.gym_ids import register_gym_id

GYM_ID = "icprl/AngryBirds-v0"
ENTRY_POINT = "icprl_envs_angrybirds.env:AngryBirdsEnv"

register_gym_id(GYM_ID, ENTRY_POINT)
