"""Torch world model on one core: queries per second with and without batching, the cost of one PUCT decision
(S = B = 32, perturbation strategy with J = 12 neighbors) — the shipped checkpoint's architecture, random weights
(the cost does not depend on them) — and the torch policy's cost on PHYRE with and without remembered logits.

Workload: the projectile test env (`tests/plugins/icprl-testenv`, task toss-01), whose codec has only 25 actions, so
a decision's 32 samples and their neighbours are few distinct actions to score (the script prints the world-model
queries per decision); on an env with a larger action space a decision asks for more and costs more. Baseline for
the queries/s: the same 256 queries one call each, in the same run. The PUCT decision's cost has no baseline (a cost,
not a ratio). Nothing is remembered in these two (`remember=0`): they measure the network.

Policy: an episode of the shipped `all` checkpoint's torch policy on PHYRE's first test task, 10 attempts from the
same scene (512 actions ranked per attempt), with the world model's remembered logits (the default) against
`remember=0` (the baseline, every attempt recomputed), the same attempts in the same run; the script checks that both
answer the same.

Own agent: the torch policy and the torch world model on the shipped `all` checkpoint, the PUCT search (the env's
default strategy, S = B = 32) on PHYRE's first 4 test tasks, 10 attempts each, through the runner, best of 3
alternating rounds, each from nothing remembered: the two built by the registry, which share one network and its
remembered logits, against the baseline of a policy and a world model loaded on their own (two networks, two
memories), the same episodes in the same run; the script checks that both give the same records.

Fixed passes: the price of a pair's logits having the same bits in any batch (`world_model.bin_logits` sends
exactly ROWS rows through the network per pass, the last pass padded). The network of the shipped `all` that answers
PHYRE, on PHYRE's first test scene, best of 5 alternating rounds, one thread: its 512 actions (a policy decision)
and 12 of them (a search's few fresh queries), against the baseline of the same network in passes of up to 256 rows,
unpadded (the rule before), in the same run.
"""

from __future__ import annotations

import gc
import sys
import tempfile
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "plugins" / "icprl-testenv"))

from icprl_testenv.env import TossEnv  # noqa: E402

from icprl_core.agent import Agent  # noqa: E402
from icprl_core.builtins.mock import MockPolicy  # noqa: E402
from icprl_core.builtins.scoring import PerturbationStrategy  # noqa: E402
from icprl_core.env import start  # noqa: E402
from icprl_core.models import AgentConfig, DecisionRequest, EpisodeJob, SearchConfig, WorldModelQuery  # noqa: E402
from icprl_core.plugins import registry  # noqa: E402
from icprl_core.runner import drive, play_episode  # noqa: E402
from icprl_models_torch import checkpoint  # noqa: E402
from icprl_models_torch.model import (ModelConfig, WorldModelNet, encode_images, encode_text, members,  # noqa: E402
                                      serving)
from icprl_models_torch.policy import TorchPolicy  # noqa: E402
from icprl_models_torch.world_model import REMEMBERED, TorchWorldModel, bin_logits, query_text  # noqa: E402

QUERIES = 256


def main() -> None:
    torch.set_num_threads(1)
    folder = Path(tempfile.mkdtemp()) / "wm"
    checkpoint.save(WorldModelNet(ModelConfig()), folder, {})
    wm = TorchWorldModel(model=str(folder), remember=0)
    env = TossEnv()
    env.reset(options={"task_id": "toss-01"})
    request = DecisionRequest(env="toss", task_id="toss-01", protocol=env.protocol, observation=env.observation,
                              attempt=1, seed=0, codec=env.codec)
    texts = [env.codec.format(a) for a in env.codec.actions()]
    queries = [WorldModelQuery(request=request, action_text=texts[i % len(texts)], seed=i) for i in range(QUERIES)]
    wm.predict(queries[:8])  # warm-up
    t = time.perf_counter()
    for q in queries:
        wm.predict([q])
    single = QUERIES / (time.perf_counter() - t)
    t = time.perf_counter()
    for i in range(0, QUERIES, 64):
        wm.predict(queries[i : i + 64])
    batched = QUERIES / (time.perf_counter() - t)
    print(f"toss test env ({len(texts)} actions), {QUERIES} queries, one torch thread")
    print(f"queries/s, one per call (baseline): {single:.1f}")
    print(f"queries/s, batches of 64:          {batched:.1f}  ({batched / single:.1f}x)")

    agent = Agent(PerturbationStrategy(), SearchConfig(samples=32, budget=32, neighbors=12))
    named = AgentConfig(world_model="torch", strategy="perturbation")
    decisions, started = 0, time.perf_counter()
    for seed in range(10):
        job = EpisodeJob(env="toss", task_id="toss-01", run=0, seed=seed, attempts=1)
        record = drive([play_episode(env, job, agent, named)], MockPolicy(), wm)[0]
        decisions += len(record.attempts)
    per = (time.perf_counter() - started) / decisions
    print(f"one PUCT decision (S = B = 32, J = 12) on the {len(texts)}-action test env: {1e3 * per:.1f} ms, "
          f"world-model queries per decision: {record.attempts[0].search[0]['world_model_queries']}")
    policy_episode()
    own_agent()
    fixed_passes()


def policy_episode(attempts: int = 10) -> None:
    env = registry().make_environment("phyre")
    task_id = env.task_ids("test")[0]
    start(env, task_id)
    requests = [DecisionRequest(env="phyre", task_id=task_id, protocol=env.protocol, observation=env.observation,
                                attempt=k + 1, seed=k, codec=env.codec) for k in range(attempts)]
    seconds, answers = {}, {}
    for label, remember in (("recomputed (baseline)", 0), ("remembered", REMEMBERED)):
        policy = TorchPolicy(remember=remember)
        started = time.perf_counter()
        answers[label] = [policy.propose([request], 1)[0] for request in requests]
        seconds[label] = time.perf_counter() - started
    assert answers["remembered"] == answers["recomputed (baseline)"]
    print(f"torch policy, PHYRE {task_id}, {attempts} attempts from one scene (512 actions ranked each):")
    for label, s in seconds.items():
        print(f"  {label:22s} {s:.2f} s")
    print(f"  remembered logits: {seconds['recomputed (baseline)'] / seconds['remembered']:.1f}x faster, same answers")


def own_agent(tasks: int = 4, attempts: int = 10, rounds: int = 3) -> None:
    env = registry().make_environment("phyre")
    config = AgentConfig(policy="torch", world_model="torch", world_model_options={"model": "all"})
    agent = Agent(registry().build("scoring_strategies", env.protocol.default_strategy), config.search)
    jobs = [EpisodeJob(env="phyre", task_id=task_id, run=0, seed=k, attempts=attempts)
            for k, task_id in enumerate(env.task_ids("test")[:tasks])]
    builds = {"loaded on their own (baseline)": lambda: (TorchPolicy(), TorchWorldModel(model="all")),
              "one network, shared": lambda: (registry().build("policies", "torch"),
                                             registry().build("world_models", "torch", model="all"))}
    best, records = dict.fromkeys(builds, float("inf")), {}
    for r in range(rounds):  # alternating, each round from nothing remembered (the models are built anew)
        for label in list(builds)[:: 1 if r % 2 else -1]:
            policy, wm = builds[label]()
            started = time.perf_counter()
            done = [drive([play_episode(env, job, agent, config)], policy, wm)[0] for job in jobs]
            best[label] = min(best[label], time.perf_counter() - started)
            records.setdefault(label, [record.model_dump(exclude={"timing"}) for record in done])
            del policy, wm
            gc.collect()
    assert len(set(map(repr, records.values()))) == 1, "sharing the network changed the records"
    print(f"own agent (torch policy + torch world model, `all`, {env.protocol.default_strategy}, S = B = 32), PHYRE's "
          f"first {tasks} test tasks x {attempts} attempts, best of {rounds}:")
    for label, s in best.items():
        print(f"  {label:32s} {s:.2f} s")
    base, fast = best["loaded on their own (baseline)"], best["one network, shared"]
    print(f"  one network: {fast / base:.2f}x the baseline's time, the same records")


@torch.no_grad()
def unpadded(net, pairs: list, chunk: int = 256) -> torch.Tensor:
    """The baseline: the pairs through the network in passes of up to `chunk` rows, the last one as long as it is."""
    config, observation = net.config, pairs[0][0].observation  # one scene
    images = encode_images([observation.annotated], config.image_size)
    states = encode_text([observation.text], config.state_length)
    texts = encode_text([query_text(r.env, t, config.action_decimals) for r, t in pairs], config.text_length)
    (member,) = members(net)
    features, state = member.encode_image(images), member.read_state(states)
    index = torch.zeros(len(texts), dtype=torch.long)  # each pair's observation, gathered as bin_logits does
    return torch.cat([member.score(features[index[i : i + chunk]], texts[i : i + chunk], state[index[i : i + chunk]])
                      for i in range(0, len(texts), chunk)])


def fixed_passes(rounds: int = 5) -> None:
    env = registry().make_environment("phyre")
    task_id = env.task_ids("test")[0]
    start(env, task_id)
    request = DecisionRequest(env="phyre", task_id=task_id, protocol=env.protocol, observation=env.observation,
                              attempt=1, seed=0, codec=env.codec)
    net = serving(TorchWorldModel(model="all", remember=0).net, "phyre")  # the routed checkpoint's PHYRE network
    texts = [env.codec.format(a) for a in env.codec.actions()]
    print(f"fixed passes, `all`'s PHYRE network on PHYRE {task_id}, best of {rounds}, one thread:")
    for count in (len(texts), 12):
        pairs = [(request, text) for text in texts[:count]]
        best = {"fixed passes": float("inf"), "unpadded (baseline)": float("inf")}
        for _ in range(rounds):
            for label, compute in (("fixed passes", lambda: bin_logits(net, pairs, torch.device("cpu"))),
                                   ("unpadded (baseline)", lambda: unpadded(net, pairs))):
                started = time.perf_counter()
                compute()
                best[label] = min(best[label], time.perf_counter() - started)
        ratio = best["fixed passes"] / best["unpadded (baseline)"]
        print(f"  {count} pairs: {1e3 * best['fixed passes']:.1f} ms vs {1e3 * best['unpadded (baseline)']:.1f} ms "
              f"unpadded ({ratio:.2f}x the baseline's time)")


if __name__ == "__main__":
    main()
