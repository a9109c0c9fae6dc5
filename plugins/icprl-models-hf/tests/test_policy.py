"""The hf policy answers batches of decision requests and runs benchmark episodes end to end."""

from __future__ import annotations

import json

import pytest

from icprl_core.bench import BenchConfig, run_bench
from icprl_core.models import AgentConfig, SearchConfig
from icprl_core.plugins import registry
from icprl_models_hf.policy import HFPolicy


def test_propose_gives_n_samples_per_request_from_their_seeds(tiny_model_path, toss, first_train_request):
    env = registry().make_environment(toss)
    policy = HFPolicy(str(tiny_model_path), max_new_tokens=4)
    requests = [first_train_request(env, 1), first_train_request(env, 2)]
    answers = policy.propose(requests, n=4)
    assert [len(a) for a in answers] == [4, 4] and all(isinstance(t, str) for a in answers for t in a)
    assert policy.propose(requests, n=4) == answers
    chunked = HFPolicy(str(tiny_model_path), max_new_tokens=4, batch_size=1).propose(requests, n=4)
    assert [len(a) for a in chunked] == [4, 4]


def test_bad_options_are_refused(tiny_model_path):
    with pytest.raises(ValueError, match="top_p"):
        HFPolicy(str(tiny_model_path), top_p=0)
    with pytest.raises(ValueError, match="temperature"):
        HFPolicy(str(tiny_model_path), temperature=-1)


@pytest.mark.parametrize("world_model, strategy", [(None, None), ("hf", "perturbation"), ("hf", "lcb")])
def test_bench_runs_end_to_end_with_the_tiny_model(tiny_model_path, toss, tmp_path, world_model, strategy):
    options = {"model": str(tiny_model_path), "max_new_tokens": 8}
    config = BenchConfig(
        envs=[toss], tasks=1, attempts=2, seed=0,
        agent=AgentConfig(policy="hf", policy_options=options, world_model=world_model,
                          world_model_options=options if world_model else {}, strategy=strategy,
                          search=SearchConfig(samples=3, budget=2, neighbors=2, temperatures=2)),
    )
    summary = run_bench(config, tmp_path)
    assert summary[toss]["episodes"] == 1
    records = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert all(r["error"] is None and r["attempts_used"] >= 1 for r in records)
    assert {r["world_model"] for r in records} == {world_model}
