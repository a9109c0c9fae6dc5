"""The hf backends count their own tokens: each prompt's tokens (images included) once, each sample's generated tokens,
and a cost when given prices."""

from __future__ import annotations

import pytest

from icprl_core.models import WorldModelQuery, total_usage
from icprl_core.plugins import registry
from icprl_core.prompting import vla_prompt
from icprl_models_hf.policy import HFPolicy
from icprl_models_hf.world_model import HFWorldModel


def test_policy_answers_count_the_prompt_once_and_every_sample(tiny_model_path, toss, first_train_request):
    env = registry().make_environment(toss)
    policy = HFPolicy(str(tiny_model_path), max_new_tokens=4, price_in=1.0, price_out=10.0)
    requests = [first_train_request(env, 1), first_train_request(env, 2)]
    encoded = [policy.chat.encode(vla_prompt(r), reserve=4) for r in requests]
    for samples, prompt in zip(policy.propose(requests, n=3), encoded):
        usages = [a.usage for a in samples]
        assert [u.tokens_in for u in usages] == [len(prompt.ids), 0, 0]
        assert all(0 <= u.tokens_out <= 4 for u in usages)
        spent = total_usage(usages)
        assert spent.cost == pytest.approx((spent.tokens_in * 1.0 + spent.tokens_out * 10.0) / 1e6)


def test_world_model_predictions_count_their_prompt_and_reply(tiny_model_path, toss, first_train_request):
    env = registry().make_environment(toss)
    model = HFWorldModel(str(tiny_model_path), max_new_tokens=6)
    queries = [WorldModelQuery(request=first_train_request(env, 5), action_text=f"Angle: {a}, Power: 3",
                               temperature=0.7, seed=a) for a in (15, 45)]
    for prediction in model.predict(queries):
        assert prediction.usage.tokens_in > 0 and 0 <= prediction.usage.tokens_out <= 6
        assert prediction.usage.cost is None  # no prices given

