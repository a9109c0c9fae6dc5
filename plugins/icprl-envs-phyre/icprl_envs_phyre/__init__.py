"""PHYRE-style and I-PHYRE-style environments for ICPRL (the paper's two training domains)."""

from icprl_core.gym_ids import register_gym_id

GYM_IDS = {
    "icprl/PHYRE-v0": "icprl_envs_phyre.phyre.env:PhyreEnv",
    "icprl/IPHYRE-v0": "icprl_envs_phyre.iphyre.env:IPhyreEnv",
}

for _gym_id, _entry_point in GYM_IDS.items():
    register_gym_id(_gym_id, _entry_point)
