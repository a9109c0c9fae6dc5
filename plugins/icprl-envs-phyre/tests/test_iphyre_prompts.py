"""The prompts a policy and a world model receive in a real episode: each names the game's own gray blocks, with no
`$placeholder` left (they used to read "0 to $max_index; this game has $n_blocks" in every game)."""

from pathlib import Path

import numpy as np
import pytest

from icprl_core.agent import Agent
from icprl_core.builtins.scoring import PerturbationStrategy
from icprl_core.models import AgentConfig, EpisodeJob, Prediction, SearchConfig
from icprl_core.prompting import vla_prompt, wm_prompt
from icprl_core.runner import drive, play_episode
from icprl_envs_phyre.iphyre.env import IPhyreEnv

FIXTURE = Path(__file__).parent / "data" / "iphyre" / "reference_games.json"
AGENT = AgentConfig(policy="recording", world_model="recording", strategy="perturbation")


class RecordingPolicy:
    """Answers MOCK plans through the request's codec, keeping every request it is asked."""

    def __init__(self):
        self.requests = []

    def propose(self, requests, n):
        self.requests += requests
        return [[r.codec.mock(np.random.default_rng(r.seed + k), []) for k in range(n)] for r in requests]


class RecordingWorldModel:
    """Predicts a coin flip for every plan, keeping every query it is asked."""

    def __init__(self):
        self.queries = []

    def predict(self, queries):
        self.queries += queries
        return [Prediction(p_succ=0.5, text="unsure") for _ in queries]


def play_every_test_game(env):
    """One attempt of each test game, the agent searching with its world model; what the models were asked, by game."""
    agent = Agent(PerturbationStrategy(), SearchConfig(samples=2, budget=2, neighbors=1))
    asked = {}
    for task_id in env.task_ids("test"):
        policy, world_model = RecordingPolicy(), RecordingWorldModel()
        job = EpisodeJob(env="iphyre", task_id=task_id, run=0, seed=5, attempts=1)
        (record,) = drive([play_episode(env, job, agent, AGENT)], policy, world_model)
        assert record.task_id == task_id and record.attempts_used == 1
        asked[task_id] = (policy.requests, world_model.queries)
    return asked


def names_its_gray_blocks(text, n_blocks):
    """The state lists gray blocks 0..n-1 and no other."""
    return all(f"Gray block {i}:" in text for i in range(n_blocks)) and f"Gray block {n_blocks}:" not in text


@pytest.mark.parametrize("options", [{}, {"task_file": str(FIXTURE)}], ids=["own games", "reference games"])
def test_every_test_games_prompts_name_its_own_blocks_and_no_placeholder(options):
    env = IPhyreEnv(**options, record_keyframes=False)
    asked = play_every_test_game(env)
    counts = set()
    for task_id, (requests, queries) in asked.items():
        n = len(env.games.game(task_id).params.eliminable_blocks)
        counts.add(n)
        assert requests and queries, task_id
        for request in requests:
            text = vla_prompt(request).text
            assert f"(0 to {n - 1}; this game has {n})" in text, task_id
            assert "$" not in text and names_its_gray_blocks(text, n), task_id
        for query in queries:
            text = wm_prompt(query).text
            assert f"Plan: {query.action_text}" in text, task_id
            assert "$" not in text and names_its_gray_blocks(text, n), task_id
    assert len(counts) > 1  # games of several block counts: one class-wide prompt could not pass


def test_the_protocol_follows_the_game_after_each_reset():
    env = IPhyreEnv()
    by_count = {}
    for task_id in env.task_ids("all"):
        env.reset(options={"task_id": task_id})
        assert env.protocol.prompts.action_format == env.codec.instructions, task_id
        by_count.setdefault(env.codec.n_blocks, env.protocol)
        assert env.protocol is by_count[env.codec.n_blocks]  # one protocol per block count, shared
    assert len(by_count) > 1 and len({p.prompts.action_format for p in by_count.values()}) == len(by_count)
