"""The torch policy: ranks a real env's actions by the shipped network, samples distinct answers with the decision's
seed, does not repeat a failed attempt, and plays through `icprl bench`."""

import json
import subprocess
import sys

import numpy as np
import pytest

from icprl_core.env import start
from icprl_core.models import DecisionRequest, HistoryEntry, WorldModelQuery
from icprl_core.plugins import registry
from icprl_models_torch.history import distances, failed_attempts, nearness
from icprl_models_torch.policy import TorchPolicy
from icprl_models_torch import world_model
from icprl_models_torch.world_model import TorchWorldModel


def decision(env_name: str, task: int = 0, seed: int = 1, history=()) -> DecisionRequest:
    env = registry().make_environment(env_name)
    task_id = env.task_ids("test")[task]
    start(env, task_id)
    return DecisionRequest(env=env_name, task_id=task_id, protocol=env.protocol, observation=env.observation,
                           attempt=len(history) + 1, history=list(history), seed=seed, codec=env.codec)


@pytest.fixture(scope="module")
def policy():
    return TorchPolicy(temperature=0.3)


@pytest.fixture(scope="module")
def phyre_request():
    return decision("phyre")


def test_the_policy_is_a_registered_plugin():
    assert registry().get("policies", "torch").distribution == "icprl-models-torch"  # found by its entry point
    assert isinstance(registry().build("policies", "torch", candidates=8), TorchPolicy)


def test_at_temperature_zero_it_answers_the_world_model_s_best_action(phyre_request):
    """The policy's ranking is the torch world model's p̂ on the same checkpoint, over PHYRE's whole space."""
    codec = phyre_request.codec
    texts = [codec.format(a) for a in codec.actions()]
    wm = TorchWorldModel(model="all")
    p = [x.p_succ for x in wm.predict([WorldModelQuery(request=phyre_request, action_text=t) for t in texts])]
    assert TorchPolicy(temperature=0).propose([phyre_request], 3) == [[texts[int(np.argmax(p))]] * 3]


def test_answers_are_draws_from_the_tempered_softmax(policy, phyre_request):
    pool = policy.pool(phyre_request, np.random.default_rng(phyre_request.seed))
    scores = policy.scores([(phyre_request, t) for t in pool])
    share = np.exp((scores - scores.max()) / policy.temperature)
    share /= share.sum()
    answers = policy.propose([phyre_request], 4000)[0]
    for i in np.argsort(-share)[:3]:
        assert answers.count(pool[i]) / 4000 == pytest.approx(share[i], abs=0.03)
    assert all(phyre_request.codec.parse(t) for t in answers)


def test_answers_follow_the_decision_s_seed_not_the_batch(policy, phyre_request):
    other = decision("phyre", task=3, seed=7)
    first, second = policy.propose([phyre_request, other], 32)
    assert policy.propose([phyre_request], 32) == [first] and policy.propose([other], 32) == [second]
    assert policy.propose([phyre_request.model_copy(update={"seed": 2})], 32) != [first]


def test_a_failed_attempt_and_its_neighbourhood_are_not_proposed_again(phyre_request):
    greedy = TorchPolicy(temperature=0)
    best = greedy.propose([phyre_request], 1)[0][0]
    failed = HistoryEntry(attempt=1, action_text=best, valid=True)
    again = decision("phyre", history=[failed])
    codec = again.codec
    answers = greedy.propose([again], 64)[0]
    assert all(codec.distance(codec.parse(t), codec.parse(best)) >= codec.epsilon for t in answers)
    # where attempts do not restart from one state (Pooltool's table moves on), the history does not narrow it
    moving = again.model_copy(update={"protocol": again.protocol.model_copy(update={"resets_between_attempts": False})})
    assert greedy.propose([moving], 1)[0][0] == best


def test_repel_moves_the_answers_away_from_a_failed_attempt(phyre_request):
    """repel lowers each candidate's score by repel · exp(−(d / ε)² / 2) per failed attempt: 1 at the failed action,
    e^−½ one ε away (PHYRE: the next cell, same radius), about nothing far off."""
    best = TorchPolicy(temperature=0).propose([phyre_request], 1)[0][0]
    again = decision("phyre", history=[HistoryEntry(attempt=1, action_text=best, valid=True)])
    assert TorchPolicy().repel == 1.0  # the default, chosen on validation shares
    codec, failed = again.codec, again.codec.parse(best)
    beside = codec.format(failed.model_copy(update={"cell": failed.cell + (1 if failed.cell % 8 else -1)}))
    far = codec.format(failed.model_copy(update={"cell": 65 - failed.cell, "radius": 9 - failed.radius}))
    near = lambda request, texts: nearness(distances(codec, [codec.parse(t) for t in texts], failed_attempts(request)),
                                           codec.epsilon)
    assert near(again, [best, beside]) == pytest.approx([1.0, np.exp(-0.5)])
    assert near(again, [far])[0] < 0.05 or codec.distance(codec.parse(far), failed) < 2 * codec.epsilon
    assert near(phyre_request, [best, beside]).tolist() == [0.0, 0.0]  # no history, nothing to move from
    plain, repelled = TorchPolicy(temperature=0, repel=0), TorchPolicy(temperature=0, repel=100.0)
    pool = plain.pool(again, np.random.default_rng(again.seed))
    scores = plain.scores([(again, t) for t in pool])
    assert plain.propose([again], 1)[0][0] == pool[int(np.argmax(scores))]
    moved = repelled.propose([again], 1)[0][0]
    assert moved == pool[int(np.argmax(scores - 100.0 * near(again, pool)))]
    assert codec.distance(codec.parse(moved), failed) > 2 * codec.epsilon
    with pytest.raises(ValueError, match="repel must be non-negative, got -1.0"):
        TorchPolicy(repel=-1)


def test_the_own_agent_s_world_model_asks_no_pass_the_policy_paid_for(phyre_request, monkeypatch):
    """The policy `torch` and the world model `torch` of one checkpoint share its network and remembered logits: the
    search's questions about the policy's candidates are answered from memory, as a world model of its own answers."""
    policy = registry().build("policies", "torch")
    wm = registry().build("world_models", "torch", model="all")
    assert wm is policy.ranker
    assert registry().build("world_models", "torch", model="all/recipe") is not wm
    candidates = policy.propose([phyre_request], 32)[0]
    queries = [WorldModelQuery(request=phyre_request, action_text=t, seed=i) for i, t in enumerate(candidates)]
    passes = []
    compute = world_model.bin_logits
    monkeypatch.setattr(world_model, "bin_logits", lambda net, pairs, device: passes.append(len(pairs)) or
                        compute(net, pairs, device))
    answers = wm.predict(queries)
    assert passes == []
    assert answers == TorchWorldModel(model="all").predict(queries) and passes  # computed, the same answers


def test_a_space_larger_than_the_candidates_is_sampled():
    """Angry Birds has 9,191 shots: the policy scores `candidates` uniform draws of them."""
    request = decision("angrybirds")
    answers = TorchPolicy(candidates=64, temperature=10.0).propose([request], 400)[0]
    assert 32 < len(set(answers)) <= 64 and len(answers) == 400
    assert all(request.codec.parse(t) for t in answers)


def test_icprl_bench_plays_the_torch_policy_and_a_bad_option_is_one_line(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "icprl_core", "bench", "--env", "iphyre", "--tasks", "1",
                           "--attempts", "3", "--policy", "torch", "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    tried = [a["action_text"] for a in record["attempts"]]
    assert all(a["valid"] for a in record["attempts"]) and len(set(tried)) == len(tried)
    assert "| torch |" in (out / "summary.md").read_text()
    bad = subprocess.run([sys.executable, "-m", "icprl_core", "bench", "--env", "iphyre", "--tasks", "1", "--policy",
                          "torch", "--policy-option", "candidates=0", "--out", str(tmp_path / "bad")],
                         capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode != 0 and "candidates must be at least 1, got 0" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
