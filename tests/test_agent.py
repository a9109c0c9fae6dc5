"""The agent's search record: the summary and, per candidate, prior, visits, Q, chosen and what the world model said."""

import json

import pytest
from icprl_testenv.env import TossEnv

from icprl_core.agent import PREDICTION_CHARS, Agent, ModelCall, PolicyCall
from icprl_core.builtins.mock import MockPolicy
from icprl_core.builtins.oracle import OracleWorldModel
from icprl_core.builtins.scoring import GREEDY_TEMPERATURE, LCBStrategy, PerturbationStrategy
from icprl_core.env import Simulator
from icprl_core.models import (
    AgentConfig,
    DecisionRequest,
    EpisodeJob,
    EpisodeRecord,
    Prediction,
    Score,
    SearchConfig,
    WorldModelQuery,
)
from icprl_core.runner import drive, play_episode

SUMMARY_KEYS = {"candidates", "valid_samples", "chosen_q", "iterations", "stop", "world_model_queries",
                "world_model_failures", "per_candidate"}


def request_for(env: TossEnv, task: str = "toss-03", seed: int = 5) -> DecisionRequest:
    env.reset(options={"task_id": task})
    return DecisionRequest(env="toss", task_id=task, protocol=env.protocol, observation=env.observation, attempt=1,
                           seed=seed, codec=env.codec, simulator=Simulator(env))


def decide(agent: Agent, request: DecisionRequest, samples: list[str], world_model):
    """Drive one decision by hand: the samples to its policy call, the world model's answers to its model calls."""
    asked = []
    gen = agent.decide(request)
    call = next(gen)
    try:
        while True:
            if isinstance(call, PolicyCall):
                call = gen.send(samples)
            else:
                assert isinstance(call, ModelCall)
                asked += [(q.action_text, q.temperature) for q in call.queries]
                call = gen.send(world_model.predict(call.queries))
    except StopIteration as done:
        return done.value, asked


def check_candidates(search: dict, executed: str) -> list[dict]:
    rows = search["per_candidate"]
    assert len(rows) == search["candidates"]
    assert sum(r["prior"] for r in rows) == pytest.approx(1.0)
    scored = search["iterations"] - (1 if search["stop"] == "same_pick" else 0)  # that stop's pick is not scored
    assert sum(r["visits"] for r in rows) == scored
    (chosen,) = [r for r in rows if r["chosen"]]
    assert chosen["action"] == executed and chosen["q"] == search["chosen_q"] and chosen["visits"] > 0
    assert chosen["q"] == max(r["q"] for r in rows if r["visits"] > 0)
    assert json.loads(json.dumps(search, allow_nan=False)) == search  # JSON-safe as it is
    return rows


SAMPLES = ["Angle: 45, Power: 3"] * 3 + ["Angle: 60, Power: 4"] * 2 + ["nonsense", "Angle: 15, Power: 5",
                                                                       "angle:45,power:3"]


def test_perturbation_records_each_candidate_with_the_world_models_own_answer():
    env = TossEnv()
    request = request_for(env)
    agent = Agent(PerturbationStrategy(), SearchConfig(samples=len(SAMPLES), budget=8, neighbors=0))
    decision, asked = decide(agent, request, SAMPLES, OracleWorldModel())
    assert set(decision.search) == SUMMARY_KEYS
    rows = check_candidates(decision.search, decision.text)
    assert [r["action"] for r in rows] == ["Angle: 45, Power: 3", "Angle: 60, Power: 4", "Angle: 15, Power: 5"]
    assert [r["prior"] for r in rows] == [4 / 7, 2 / 7, 1 / 7]  # the unparseable sample dropped, 4 of 45/3
    for row in rows:  # each candidate's own query, at temperature 0, and what the simulator says it does
        assert (row["action"], GREEDY_TEMPERATURE) in asked
        truth = OracleWorldModel().predict([WorldModelQuery(request=request, action_text=row["action"])])[0]
        assert (row["p_succ"], row["prediction"]) == (truth.p_succ, truth.text)
        assert row["prediction"].startswith("The ball landed at")
        if row["visits"]:  # no neighbors: v = p_succ at every scoring of a deterministic model
            assert row["q"] == pytest.approx(row["p_succ"])


class TemperatureEcho:
    """A world model whose p_succ depends on the temperature and whose text names the query it answers."""

    def predict(self, queries):
        return [Prediction(p_succ=min(1.0, q.temperature / 2), text=f"{q.action_text} @ {q.temperature!r}")
                for q in queries]


def test_lcb_records_the_candidates_first_temperature_answer():
    env = TossEnv()
    request = request_for(env)
    agent = Agent(LCBStrategy(), SearchConfig(samples=len(SAMPLES), budget=6, temperatures=3))
    decision, asked = decide(agent, request, SAMPLES, TemperatureEcho())
    rows = check_candidates(decision.search, decision.text)
    for row in rows:
        first = next(t for text, t in asked if text == row["action"])  # its plan(i, 0) is in the first batch
        assert row["prediction"] == f"{row['action']} @ {first!r}" and row["p_succ"] == first / 2


class OnlyAsksAbout:
    """A third-party strategy that never queries the candidate itself, only one fixed action."""

    def __init__(self, text):
        self.text = text

    def queries(self, codec, action, config, rng):
        return [(self.text, 0.0)]

    def combine(self, p_succ, config):
        return Score(v=p_succ[0], mu_p=0.0)


def test_a_candidate_the_world_model_was_never_asked_about_has_null_prediction():
    env = TossEnv()
    request = request_for(env)
    agent = Agent(OnlyAsksAbout("Angle: 60, Power: 4"), SearchConfig(samples=len(SAMPLES), budget=4))
    decision, _ = decide(agent, request, SAMPLES, TemperatureEcho())
    rows = {r["action"]: r for r in check_candidates(decision.search, decision.text)}
    assert rows["Angle: 60, Power: 4"]["prediction"] == "Angle: 60, Power: 4 @ 0.0"  # asked, for another candidate
    for text in ("Angle: 45, Power: 3", "Angle: 15, Power: 5"):
        assert rows[text]["p_succ"] is None and rows[text]["prediction"] is None


class Verbose:
    def predict(self, queries):
        return [Prediction(p_succ=0.5, text="x" * (PREDICTION_CHARS + 10), failed=True) for _ in queries]


def test_long_predictions_are_cut_and_failed_replies_marked():
    env = TossEnv()
    agent = Agent(PerturbationStrategy(), SearchConfig(samples=4, budget=2, neighbors=1))
    decision, _ = decide(agent, request_for(env), ["Angle: 45, Power: 3"] * 4, Verbose())
    (row,) = decision.search["per_candidate"]
    assert row["prediction"].startswith("x" * PREDICTION_CHARS) and "10 more characters not shown" in row["prediction"]
    assert row["failed"] is True and decision.search["world_model_failures"] == 2


@pytest.mark.parametrize("mode", ["single", "steps"])
def test_episode_records_carry_the_candidates_of_every_decision(mode):
    agent = Agent(PerturbationStrategy(), SearchConfig(samples=8, budget=6), world_model_uses_temperature=False)
    job = EpisodeJob(env="toss", task_id="toss-05", run=0, seed=9, attempts=2)
    config = AgentConfig(world_model="oracle", strategy="perturbation")
    record = drive([play_episode(TossEnv(mode=mode), job, agent, config)], MockPolicy(), OracleWorldModel())[0]
    for attempt in record.attempts:
        executed = [s.action_text for s in attempt.steps] if attempt.steps else [attempt.action_text]
        assert len(attempt.search) == len(executed)
        for search, text in zip(attempt.search, executed):
            check_candidates(search, text)
    assert EpisodeRecord.model_validate_json(record.model_dump_json()) == record
