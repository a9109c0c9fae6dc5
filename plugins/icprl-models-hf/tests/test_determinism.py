"""Same seed, same episodes: the hf backends' samples depend on each request's own seed, not on its batch or worker."""

from __future__ import annotations

import pytest

from icprl_core.models import WorldModelQuery
from icprl_core.plugins import registry
from icprl_core.testing import bench_records
from icprl_models_hf.policy import HFPolicy
from icprl_models_hf.world_model import HFWorldModel


def test_a_requests_samples_are_the_same_alone_and_inside_a_larger_batch(tiny_model_path, toss, first_train_request):
    env = registry().make_environment(toss)
    policy = HFPolicy(str(tiny_model_path), max_new_tokens=8, temperature=1.0)
    requests = [first_train_request(env, seed) for seed in (11, 12, 13, 14)]
    alone = [policy.propose([r], n=3)[0] for r in requests]
    assert len({text for samples in alone for text in samples}) > 3  # really sampled
    assert policy.propose(requests, n=3) == alone
    assert policy.propose(requests[::-1], n=3) == alone[::-1]
    chunked = HFPolicy(str(tiny_model_path), max_new_tokens=8, temperature=1.0, batch_size=3)
    assert chunked.propose(requests, n=3) == alone


def _bench(model, out, *extra: str) -> list[dict]:
    return bench_records(out, "--env", "phyre", "--policy", "hf", "--model", str(model), "--policy-option",
                         "max_new_tokens=12", "--tasks", "4", "--attempts", "2", "--seed", "3", *extra)


@pytest.mark.skipif("phyre" not in registry().names("environments"), reason="needs icprl-envs-phyre installed")
def test_bench_gives_the_same_episodes_with_one_or_two_workers_and_any_batch_size(tiny_model_path, tmp_path):
    one = _bench(tiny_model_path, tmp_path / "w1", "--workers", "1", "--batch-size", "4")
    two = _bench(tiny_model_path, tmp_path / "w2", "--workers", "2", "--batch-size", "2")
    assert len(one) == 4 and all(r["error"] is None for r in one)
    assert len({a["action_text"] for r in one for a in r["attempts"]}) > 1
    assert two == one


def test_world_model_replies_are_the_same_alone_and_inside_a_larger_batch(tiny_model_path, toss, first_train_request):
    env = registry().make_environment(toss)
    request = first_train_request(env, 5)
    model = HFWorldModel(str(tiny_model_path), max_new_tokens=8)
    queries = [WorldModelQuery(request=request, action_text=f"Angle: {a}, Power: 3", temperature=t, seed=i)
               for i, (a, t) in enumerate([(15, 0.3), (45, 1.0), (75, 0.0), (45, 0.7)])]
    alone = [model.predict([q])[0] for q in queries]
    batched = model.predict(queries)
    assert [p.text for p in batched] == [p.text for p in alone]  # the sampled reply (the random model's is unusable)
    assert [p.p_succ for p in batched] == pytest.approx([p.p_succ for p in alone], abs=1e-6)
