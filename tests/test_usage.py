"""Tokens and cost: what answers and predictions carry is summed per decision, kept on steps and attempts, totalled
per env and shown in the report; models that report none (MOCK, the oracle) leave every usage empty."""

import pickle

from icprl_testenv.env import TossEnv

from icprl_core.agent import Agent
from icprl_core.builtins.mock import MockPolicy
from icprl_core.builtins.oracle import OracleWorldModel
from icprl_core.builtins.scoring import PerturbationStrategy
from icprl_core.metrics import summarize_env
from icprl_core.models import AgentConfig, Answer, EpisodeJob, SearchConfig, Usage, total_usage
from icprl_core.report import markdown_table
from icprl_core.runner import drive, play_episode

AGENT = AgentConfig(policy="billed")


class BilledMock(MockPolicy):
    """MOCK's answers, each sample billed 100 tokens in (30 cached) and 7 out, the first also one replayed response."""

    def propose(self, requests, n):
        return [[Answer(text, Usage(tokens_in=100, cached=30, tokens_out=7, replayed=int(j == 0)))
                 for j, text in enumerate(samples)] for samples in super().propose(requests, n)]


class BilledOracle(OracleWorldModel):
    """The oracle, each prediction billed 50 tokens in and 2 out; counts its predictions."""

    def __init__(self):
        self.asked = 0

    def predict(self, queries):
        self.asked += len(queries)
        return [p.model_copy(update={"usage": Usage(tokens_in=50, tokens_out=2)}) for p in super().predict(queries)]


def play(mode, policy, agent=None, world_model=None, attempts=3):
    """Two toss episodes in lockstep."""
    jobs = [EpisodeJob(env="toss", task_id=t, run=0, seed=11, attempts=attempts) for t in ("toss-01", "toss-04")]
    records = drive([play_episode(TossEnv(mode=mode), job, agent or Agent(), AGENT) for job in jobs], policy,
                    world_model)
    assert all(not isinstance(r, BaseException) for r in records), records
    return records


def test_usage_adds_up_and_prices_per_million_tokens():
    spent = Usage(tokens_in=1_000_000, cached=400_000, tokens_out=10_000)
    assert spent.priced(2.0, 8.0).cost == 2.0 + 0.08
    assert spent.priced(2.0, 8.0, price_cached=0.5).cost == 1.2 + 0.2 + 0.08
    assert spent.priced(None, None) == spent and spent.cost is None
    both = spent.priced(1.0, 0.0) + Usage(replayed=2)
    assert (both.tokens_in, both.replayed, both.cost) == (1_000_000, 2, 1.0)
    assert total_usage([None, None]) is None and total_usage([None, Usage(tokens_out=3)]) == Usage(tokens_out=3)
    answer = pickle.loads(pickle.dumps(Answer("Angle: 15, Power: 1", Usage(tokens_in=4))))
    assert answer == "Angle: 15, Power: 1" and answer.usage == Usage(tokens_in=4)


def test_a_policy_only_attempt_keeps_the_usage_of_its_sample():
    records = play("single", BilledMock())
    for record in records:
        assert all(a.usage == Usage(tokens_in=100, cached=30, tokens_out=7, replayed=1) for a in record.attempts)
    total = summarize_env(records).usage
    attempts = sum(r.attempts_used for r in records)
    assert total == Usage(tokens_in=100 * attempts, cached=30 * attempts, tokens_out=7 * attempts, replayed=attempts)


def test_a_search_decision_sums_its_samples_and_its_world_model_predictions():
    wm = BilledOracle()
    agent = Agent(PerturbationStrategy(), SearchConfig(samples=6, budget=4))
    records = play("single", BilledMock(), agent=agent, world_model=wm, attempts=1)
    decisions = sum(r.attempts_used for r in records)
    expected = Usage(tokens_in=6 * 100 * decisions + 50 * wm.asked, cached=6 * 30 * decisions,
                     tokens_out=6 * 7 * decisions + 2 * wm.asked, replayed=decisions)
    assert summarize_env(records).usage == expected
    queries = sum(s["world_model_queries"] for r in records for a in r.attempts for s in a.search)
    assert queries == wm.asked  # each prediction counted once, in the decision that asked it


def test_multi_step_attempts_keep_each_step_usage_and_their_sum():
    records = play("steps", BilledMock())
    for attempt in (a for r in records for a in r.attempts):
        assert all(step.usage.tokens_in == 100 for step in attempt.steps)
        assert attempt.usage == total_usage(step.usage for step in attempt.steps)


def test_mock_and_oracle_records_carry_no_usage_and_the_report_shows_no_usage_table():
    agent = Agent(PerturbationStrategy(), SearchConfig(samples=6, budget=4))
    records = play("single", MockPolicy(), agent=agent, world_model=OracleWorldModel(), attempts=1)
    records += play("steps", MockPolicy())
    assert all(a.usage is None for r in records for a in r.attempts)
    assert all(s.usage is None for r in records for a in r.attempts for s in a.steps or [])
    summary = summarize_env(records)
    assert summary.usage == Usage()
    assert "Tokens in" not in markdown_table([{"toss": summary.model_dump()}])


def test_the_report_shows_tokens_and_cost():
    records = play("single", BilledMock())
    summary = summarize_env(records).model_dump()
    summary["usage"]["cost"] = 0.0123
    table = markdown_table([{"toss": summary}])
    attempts = sum(r.attempts_used for r in records)
    assert "| Agent | Env | Tokens in | Cached in | Tokens out | Replayed responses | Cost (USD) |" in table
    row = f"| billed | toss | {100 * attempts:,} | {30 * attempts:,} | {7 * attempts:,} | {attempts} | 0.0123 |"
    assert row in table
