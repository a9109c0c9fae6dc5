from icprl_core import hookimpl
from icprl_core.models import Score


class OptimistStrategy:
    """Scores an action by its best prediction: a third-party strategy for the registry tests."""

    def queries(self, codec, action, config, rng):
        return [(codec.format(action), 0.0)]

    def combine(self, p_succ, config):
        return Score(v=max(p_succ), mu_p=max(p_succ))


@hookimpl
def icprl_register_environments(register):
    from icprl_testenv.env import TossEnv

    register("toss", TossEnv, gym_id="icprl-test/Toss-v0")


@hookimpl
def icprl_register_scoring_strategies(register):
    register("optimist", OptimistStrategy)
