"""The `oracle` world model: the environment's own simulator, tried from the current state via snapshot/restore.

p_succ is 1 when the action solves the task, else the env's progress measure. An upper bound for analysis; it is
deterministic, so `lcb` sees no spread, and it declares `uses_temperature = False` so that each action is
simulated once per decision, whatever the temperatures asked.
"""

from __future__ import annotations

from collections.abc import Sequence

from icprl_core import hookimpl
from icprl_core.models import Prediction, WorldModelQuery


class OracleWorldModel:
    uses_images = False
    uses_temperature = False  # the simulator is deterministic: one rollout per action and decision

    def predict(self, queries: Sequence[WorldModelQuery]) -> list[Prediction]:
        return [self._try(q) for q in queries]

    @staticmethod
    def _try(query: WorldModelQuery) -> Prediction:
        simulator = query.request.simulator
        if simulator is None:
            raise RuntimeError("the oracle world model needs the decision's simulator handle (the runner gives it)")
        info = simulator.outcome(query.action_text)
        if not info["valid"]:
            return Prediction(p_succ=0.0, text=f"invalid action: {info['error']}")
        p = 1.0 if info["solved"] else float(info["progress"])
        return Prediction(p_succ=min(1.0, max(0.0, p)), text=" ".join(map(str, info.get("events", []))))


@hookimpl
def icprl_register_world_models(register):
    register("oracle", OracleWorldModel)
