"""The episode runner: attempts, history, the three protocols, batching, seeds, failure isolation."""

import numpy as np
from icprl_testenv.env import TossEnv

from icprl_core.agent import Agent
from icprl_core.builtins.mock import MockPolicy
from icprl_core.builtins.oracle import OracleWorldModel
from icprl_core.builtins.scoring import LCBStrategy, PerturbationStrategy
from icprl_core.models import AgentConfig, EpisodeJob, SearchConfig
from icprl_core.env import Simulator
from icprl_core.runner import Components, drive, play_episode

SCRIPTED = AgentConfig(policy="scripted", history_images=2)
MOCK = AgentConfig(policy="mock")


class Scripted:
    """Answers from a list, recording every batch it is asked."""

    uses_images = True

    def __init__(self, answers):
        self.answers, self.calls, self.requests = list(answers), [], []

    def propose(self, requests, n):
        self.calls.append(len(requests))
        self.requests += requests
        return [[self.answers.pop(0) if self.answers else "Angle: 15, Power: 1" for _ in range(n)] for _ in requests]


def play(env, policy, task="toss-01", attempts=None, agent=None, world_model=None):
    job = EpisodeJob(env="toss", task_id=task, run=0, seed=11, attempts=attempts)
    gen = play_episode(env, job, agent or Agent(), SCRIPTED)
    return drive([gen], policy, world_model)[0]


def test_failed_attempts_and_invalid_output_go_into_the_history_and_each_uses_an_attempt():
    policy = Scripted(["no idea", "Angle: 15, Power: 1", "Angle: 15, Power: 2", "Angle: 15, Power: 3"])
    record = play(TossEnv(), policy, attempts=4)
    assert record.attempts_used == 4 and not record.solved
    first = record.attempts[0]
    assert not first.valid and "expected 'Angle: A, Power: P'" in first.error
    history = policy.requests[-1].history
    assert [h.attempt for h in history] == [1, 2, 3]
    assert history[0].outcome.startswith("Invalid action")
    assert "landed at" in history[1].outcome
    assert [len(h.keyframes) for h in history] == [0, 5, 5]  # keyframes of the last two attempts only
    assert policy.requests[0].observation.image.shape == (48, 96, 3)


def test_solving_ends_the_episode():
    env = TossEnv()
    target = env._targets[1]
    from icprl_testenv.env import landing

    best = min(((a, p) for a in (15, 30, 45, 60, 75) for p in range(1, 6)), key=lambda ap: abs(landing(*ap) - target))
    assert abs(landing(*best) - target) <= 0.75
    record = play(env, Scripted(["Angle: 15, Power: 1", f"Angle: {best[0]}, Power: {best[1]}"]))
    assert record.solved and record.attempts_used == 2 and record.attempts[1].solved


def test_multi_step_attempt_records_its_steps():
    record = play(TossEnv(mode="steps"), Scripted(["x", "Angle: 45, Power: 1", "y"]))
    assert record.max_attempts == 1 and record.attempts_used == 1
    steps = record.attempts[0].steps
    assert len(steps) == 4 and [s.valid for s in steps[:3]] == [False, True, False]
    assert record.attempts[0].action_text.count("\n") == 3


class StepsPerTask(TossEnv):
    """A multi-step toss whose steps per attempt depend on the task, as Angry Birds' birds per level do."""

    def _load(self, task_id):
        super()._load(task_id)
        steps = 1 + int(task_id.split("-")[1]) % 3
        self.protocol = self.protocol.model_copy(update={"max_steps_per_attempt": steps})


def test_the_protocol_is_the_one_the_env_fits_to_the_task_after_its_reset():
    env = StepsPerTask(mode="steps")
    lengths = {}
    for task in ("toss-03", "toss-01", "toss-02"):  # 1 step, then 2, then 3, on the same env object
        record = play(env, Scripted([]), task=task)
        lengths[task] = len(record.attempts[0].steps or [None])
    assert lengths == {"toss-03": 1, "toss-01": 2, "toss-02": 3}


def test_carry_over_env_keeps_its_state_between_attempts():
    env = TossEnv(mode="carry")
    env.reset(options={"task_id": "toss-01"})
    box = env.box
    target_throw = min(((a, p) for a in (15, 30, 45, 60, 75) for p in range(1, 6)),
                       key=lambda ap: abs(__import__("icprl_testenv.env").env.landing(*ap) - box))
    text = f"Angle: {target_throw[0]}, Power: {target_throw[1]}"
    record = play(env, Scripted([text, text]), attempts=2)
    assert record.attempts[1].progress >= record.attempts[0].progress > 0  # the box stays pushed: no reset


def test_lockstep_batches_policy_calls_across_episodes_and_results_do_not_depend_on_batching():
    jobs = [EpisodeJob(env="toss", task_id=t, run=0, seed=5 + i) for i, t in enumerate(["toss-01", "toss-03", "toss-05"])]

    class Counting(MockPolicy):
        calls = []

        def propose(self, requests, n):
            self.calls.append(len(requests))
            return super().propose(requests, n)

    policy = Counting()
    together = drive([play_episode(TossEnv(), j, Agent(), MOCK) for j in jobs], policy, None)
    assert policy.calls[0] == 3
    alone = [drive([play_episode(TossEnv(), j, Agent(), MOCK)], MockPolicy(), None)[0] for j in jobs]
    strip = lambda r: r.model_dump(exclude={"timing"})  # noqa: E731
    assert [strip(r) for r in together] == [strip(r) for r in alone]


def test_an_episode_that_raises_does_not_lose_the_others():
    class Exploding(TossEnv):
        def _apply(self, action):
            raise RuntimeError("engine blew up")

    jobs = [EpisodeJob(env="toss", task_id="toss-01", run=0, seed=1), EpisodeJob(env="toss", task_id="toss-03", run=0, seed=2)]
    results = drive([play_episode(Exploding(), jobs[0], Agent(), MOCK), play_episode(TossEnv(), jobs[1], Agent(), MOCK)],
                    MockPolicy(), None)
    assert isinstance(results[0], RuntimeError) and results[1].attempts_used >= 1


class CountingOracle(OracleWorldModel):
    """The oracle, recording every (action, temperature) it is asked and the size of each batch."""

    def __init__(self):
        self.batches, self.texts = [], []

    def predict(self, queries):
        self.batches.append(len(queries))
        self.texts += [(q.action_text, q.temperature) for q in queries]
        return super().predict(queries)


def test_search_batches_first_scores_and_never_repeats_a_query():
    wm = CountingOracle()
    agent = Agent(PerturbationStrategy(), SearchConfig(samples=16, budget=8))
    record = play(TossEnv(), MockPolicy(), attempts=1, agent=agent, world_model=wm)
    assert len(wm.texts) == len(set(wm.texts))
    assert wm.batches[0] > 1  # candidates and their neighbors in one call
    search = record.attempts[0].search[0]
    assert search["stop"] in {"budget", "same_pick", "success"} and search["candidates"] >= 1


class CountingMock(MockPolicy):
    def __init__(self):
        super().__init__()
        self.calls = 0

    def propose(self, requests, n):
        self.calls += 1
        return super().propose(requests, n)


def test_search_rounds_of_episodes_in_lockstep_share_one_world_model_call():
    """Each round of the lockstep loop sends every waiting episode's queries in one predict call: the calls of N
    episodes together are at most the rounds of the longest one alone, not the sum."""
    config = SearchConfig(samples=16, budget=16, temperatures=3)
    tasks = ("toss-01", "toss-03", "toss-05", "toss-07")
    model_calls, rounds = [], []
    for task in tasks:
        wm, policy = CountingOracle(), CountingMock()
        wm.uses_temperature = True  # so that LCB re-scores candidates: several world-model rounds per decision
        play(TossEnv(), policy, task=task, attempts=2, agent=Agent(LCBStrategy(), config), world_model=wm)
        model_calls.append(len(wm.batches))
        rounds.append(len(wm.batches) + policy.calls)
    together = CountingOracle()
    together.uses_temperature = True
    jobs = [EpisodeJob(env="toss", task_id=t, run=0, seed=11, attempts=2) for t in tasks]
    drive([play_episode(TossEnv(), job, Agent(LCBStrategy(), config), SCRIPTED) for job in jobs], MockPolicy(), together)
    assert min(model_calls) > 1 and len(together.batches) <= max(rounds) < sum(model_calls)


def test_a_world_model_blind_to_temperature_is_asked_each_action_once_per_decision():
    config = SearchConfig(samples=16, budget=16, temperatures=8)
    blind = CountingOracle()  # the oracle declares uses_temperature = False
    agent = Agent(LCBStrategy(), config, world_model_uses_temperature=False)
    record = play(TossEnv(), MockPolicy(), attempts=1, agent=agent, world_model=blind)
    texts = [text for text, _ in blind.texts]
    assert len(texts) == len(set(texts)) == record.attempts[0].search[0]["candidates"]
    assert {t for _, t in blind.texts} == {0.0}

    seeing = CountingOracle()
    agent = Agent(LCBStrategy(), config)
    again = play(TossEnv(), MockPolicy(), attempts=1, agent=agent, world_model=seeing)
    assert len(seeing.texts) >= 8 * len(set(texts))  # K temperatures per candidate, more on re-scoring
    assert again.attempts[0].action_text == record.attempts[0].action_text  # same answers, same choice
    built = Components(AgentConfig(world_model="oracle", strategy="lcb")).agent_for(TossEnv())[0]
    assert built.world_model_uses_temperature is False


def test_oracle_does_not_disturb_the_episode():
    env = TossEnv(mode="steps")
    env.reset(options={"task_id": "toss-03"})
    env.step("Angle: 45, Power: 2")
    before = (env.box, env._steps)
    from icprl_core.models import DecisionRequest, WorldModelQuery

    request = DecisionRequest(env="toss", task_id="toss-03", protocol=env.protocol, observation=env.observation,
                              attempt=1, seed=0, codec=env.codec, simulator=Simulator(env))
    pushes = [f"Angle: {a}, Power: {p}" for a in (15, 30, 45, 60, 75) for p in range(1, 6)]
    predictions = OracleWorldModel().predict([WorldModelQuery(request=request, action_text=t) for t in pushes])
    assert (env.box, env._steps) == before  # the episode's own world is untouched
    for text, prediction in zip(pushes, predictions):  # each prediction is what that step does from this state
        replay = TossEnv(mode="steps")
        replay.reset(options={"task_id": "toss-03"})
        replay.step("Angle: 45, Power: 2")
        info = replay.step(text)[4]
        assert prediction.p_succ == (1.0 if info["solved"] else info["progress"])
        assert prediction.text == " ".join(info["events"])
    assert len({p.p_succ for p in predictions}) > 1


def test_mock_invalid_share_and_determinism():
    from icprl_core.models import DecisionRequest

    env = TossEnv()
    env.reset(options={"task_id": "toss-01"})
    request = DecisionRequest(env="toss", task_id="toss-01", protocol=env.protocol, observation=env.observation,
                              attempt=1, seed=42, codec=env.codec)
    texts = MockPolicy(invalid_share=0.5).propose([request], 400)[0]
    share = sum(1 for t in texts if "Angle" not in t) / 400
    assert 0.4 < share < 0.6
    assert texts == MockPolicy(invalid_share=0.5).propose([request], 400)[0]
    assert np.all([t.startswith("Angle") for t in MockPolicy().propose([request], 50)[0]])


class CountingToss(TossEnv):
    """Counts every frame drawn (observations and keyframes alike)."""

    frames = 0

    def _draw(self, upto=None):
        CountingToss.frames += 1
        return super()._draw(upto)


def test_a_mock_run_draws_no_frame_and_a_policy_that_looks_gets_every_image():
    CountingToss.frames = 0
    parts = Components(AgentConfig(policy="mock"))
    env = CountingToss()
    env.record_keyframes = parts.needs_images  # as Components.take_envs sets it: False for MOCK
    job = EpisodeJob(env="toss", task_id="toss-01", run=0, seed=3)
    record = drive([play_episode(env, job, Agent(), MOCK, with_observation=parts.needs_images)], MockPolicy(), None)[0]
    assert record.attempts_used == 5 and CountingToss.frames == 0
    looking = Scripted([])
    env = CountingToss()
    record = drive([play_episode(env, job, Agent(), SCRIPTED)], looking, None)[0]
    assert CountingToss.frames > 0
    for request in looking.requests:  # every decision: the scene drawn, and the last two attempts' keyframes
        assert request.observation.image.shape == (48, 96, 3) and request.observation.image.any()
        assert [len(h.keyframes) for h in request.history][-2:] == [5] * min(2, len(request.history))
    assert len(looking.requests) == record.attempts_used
