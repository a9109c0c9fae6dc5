"""Tokens and cost of the `openai` backend: the usage each response reports rides on answers and predictions, a
response read from the cache counts as replayed and never as new tokens, prices turn tokens into a cost, and a whole
`icprl bench` run totals exactly what the server reported."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from openai_scripted_server import Step, completion

from icprl_core.models import Usage, WorldModelQuery, total_usage
from icprl_core.plugins import registry
from icprl_models_openai.client import response_usage
from icprl_models_openai.policy import OpenAIPolicy
from icprl_models_openai.world_model import OpenAIWorldModel

PRICES = {"price_in": 2.0, "price_out": 8.0, "price_cached": 0.5}  # USD per million tokens


def reported(server) -> Usage:
    """The sum of the usage a scripted server sent, in the backend's terms."""
    return total_usage(response_usage({"usage": u}) for u in server.reported) or Usage()


def cost(usage: Usage) -> float:
    fresh = usage.tokens_in - usage.cached
    paid = fresh * PRICES["price_in"] + usage.cached * PRICES["price_cached"] + usage.tokens_out * PRICES["price_out"]
    return paid / 1e6


def test_policy_answers_sum_to_what_the_server_reported_and_a_repeat_is_replayed(scripted, toss_request, tmp_path):
    server = scripted()
    policy = OpenAIPolicy(base_url=server.url, model="tiny", cache=str(tmp_path), max_choices=3, **PRICES)
    requests = [toss_request, toss_request.model_copy(update={"seed": 99})]
    answers = policy.propose(requests, 7)  # three responses per request
    spent = total_usage(a.usage for samples in answers for a in samples)
    assert len(server.reported) == 6 and spent.tokens_in > 0 and spent.cached > 0
    assert spent.model_copy(update={"cost": None}) == reported(server)
    assert spent.cost == pytest.approx(cost(spent))
    per_request = [total_usage(a.usage for a in samples) for samples in answers]
    assert all(u.tokens_out > 0 for u in per_request)

    again = OpenAIPolicy(base_url=server.url, model="tiny", cache=str(tmp_path), max_choices=3, **PRICES)
    assert again.propose(requests, 7) == answers and len(server.bodies) == 6  # nothing sent again
    replayed = total_usage(a.usage for samples in again.propose(requests, 7) for a in samples)
    assert replayed == Usage(replayed=6, cost=0.0)


def test_each_prediction_carries_its_response_usage(scripted, toss_request, tmp_path):
    server = scripted(reply=lambda body: Step(body=completion(['{"prediction": "short", "p_succ": 0.3}'])))
    model = OpenAIWorldModel(base_url=server.url, model="tiny", cache=str(tmp_path))
    queries = [WorldModelQuery(request=toss_request, action_text=f"Angle: {a}, Power: 2", temperature=0.5, seed=a)
               for a in (15, 30, 45)]
    predictions = model.predict(queries)
    assert [p.usage for p in predictions] == [response_usage({"usage": u}) for u in server.reported]
    assert all(p.usage.tokens_in > 0 and p.usage.cost is None for p in predictions)  # no prices, no cost
    assert [p.usage for p in model.predict(queries)] == [Usage(replayed=1)] * 3


@pytest.mark.parametrize("usage", [None, "lots", {"prompt_tokens": -5, "completion_tokens": True},
                                   {"prompt_tokens": 1.5, "prompt_tokens_details": {"cached_tokens": "3"}}])
def test_a_usage_that_is_missing_or_not_counts_is_zero(usage):
    assert response_usage({"choices": [], "usage": usage}) == Usage()


def test_a_price_that_is_not_a_number_is_refused_at_once(scripted):
    with pytest.raises(ValueError, match="price_in must be a number"):
        OpenAIPolicy(base_url=scripted().url, model="tiny", cache=False, price_in="cheap")


needs_phyre = pytest.mark.skipif("phyre" not in registry().names("environments"),
                                 reason="the bench command needs the phyre env installed (icprl-envs-phyre)")
WRONG = Step(body=completion(["I do not know."]))  # never parses, so every episode uses all its attempts


def bench(url, out, cache, *extra):
    command = [sys.executable, "-m", "icprl_core", "bench", "--env", "phyre", "--tasks", "3", "--attempts", "3",
               "--batch-size", "1", "--policy", "openai", "--model", "m", "--out", str(out),
               "--policy-option", f"base_url={url}", "--policy-option", f"cache={cache}", *extra]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OPENAI_", "ICPRL_OPENAI_"))}
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)


@needs_phyre
def test_a_bench_run_totals_what_the_server_reported_and_a_second_run_on_the_cache_counts_only_replays(
        scripted, tmp_path):
    server = scripted(reply=lambda body: WRONG)
    prices = [option for name, value in PRICES.items() for option in ("--policy-option", f"{name}={value}")]
    first = bench(server.url, tmp_path / "first", tmp_path / "cache", *prices)
    assert first.returncode == 0, first.stderr
    (summary,) = json.loads((tmp_path / "first" / "summary.json").read_text()).values()
    spent = Usage.model_validate(summary["usage"])
    assert len(server.reported) == 9 and spent.model_copy(update={"cost": None}) == reported(server)
    assert spent.cost == pytest.approx(cost(spent))
    records = [json.loads(line) for line in (tmp_path / "first" / "episodes.jsonl").read_text().splitlines()]
    assert all(a["usage"]["tokens_in"] > 0 and a["usage"]["replayed"] == 0 for r in records for a in r["attempts"])
    table = (tmp_path / "first" / "summary.md").read_text()
    row = f"| openai[m] | phyre | {spent.tokens_in:,} | {spent.cached:,} | {spent.tokens_out:,} | 0 | {spent.cost:.4f} |"
    assert row in table
    assert f"tokens: {spent.tokens_in:,} in ({spent.cached:,} cached), {spent.tokens_out:,} out" in first.stdout

    second = bench(server.url, tmp_path / "second", tmp_path / "cache", *prices)
    assert second.returncode == 0, second.stderr
    (again,) = json.loads((tmp_path / "second" / "summary.json").read_text()).values()
    assert len(server.bodies) == 9 and Usage.model_validate(again["usage"]) == Usage(replayed=9, cost=0.0)
    report = subprocess.run([sys.executable, "-m", "icprl_core", "report", str(tmp_path / "first"),
                             str(tmp_path / "second"), "--out", str(tmp_path / "report")],
                            capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stderr
    assert "| openai[m] | phyre | 0 | 0 | 0 | 9 | 0.0000 |" in report.stdout
