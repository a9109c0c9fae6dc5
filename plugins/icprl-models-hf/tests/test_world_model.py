"""The hf world model: robust reply parsing, counted failures, the trained quantity, and its training."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from PIL import Image

from icprl_core.models import DecisionRequest, Observation, WorldModelQuery
from icprl_core.plugins import registry
from icprl_models_hf.world_model import (
    NEUTRAL_P_SUCC,
    HFWorldModel,
    UnusableReply,
    format_reply,
    label_probability,
    parse_reply,
)
from icprl_models_hf.wm_training import train_world_model, wm_loss

pytest.importorskip("icprl_envs_phyre")  # the iphyre env lends its WM prompt template


def test_parse_reply_reads_the_fenced_json_and_where_the_label_is():
    reply = 'Thinking...\n```json\n{"prediction": "the ball drops", "p_succ": 0.25}\n```'
    parsed = parse_reply(reply)
    assert parsed.prediction == "the ball drops"
    assert parsed.written_p_succ == 0.25
    assert reply[parsed.value_at:].startswith("0.25")
    bare = parse_reply('{"p_succ": 1, "prediction": "x"}')
    assert bare.written_p_succ == 1.0 and '{"p_succ": 1, "prediction": "x"}'[bare.value_at] == "1"
    assert parse_reply(format_reply("falls out", 1)).written_p_succ == 1.0


@pytest.mark.parametrize(
    "reply, reason",
    [
        ("no json at all", "no JSON object"),
        ('{"prediction": "x", "p_succ": ', "no JSON object"),
        ('{"prediction": "x" "p_succ": 0.5}', "does not parse"),
        ('{"p_succ": 0.5}', "prediction"),
        ('{"prediction": "x", "p_succ": 1.5}', "p_succ"),
        ('{"prediction": "x", "p_succ": "high"}', "p_succ"),
        ('{"prediction": "x", "p_succ": true}', "p_succ"),
        ("[1, 2]", "no JSON object"),
        ('{"prediction": "x", "p_succ": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deeply"),
        ('{"prediction": "x", "p_succ": ' + "9" * 5000 + "}", "digits"),
    ],
)
def test_unusable_replies_say_why(reply, reason):
    with pytest.raises(UnusableReply, match=reason):
        parse_reply(reply)


def test_label_probability_and_loss_by_hand():
    logits = torch.tensor([[0.0, 2.0, 0.0], [0.0, 0.0, 1.0]])  # ids: 1 = success, 2 = failure
    p = label_probability(logits, success_id=1, failure_id=2)
    assert torch.allclose(p, torch.sigmoid(torch.tensor([2.0, -1.0])))
    assert torch.allclose(label_probability(logits, 1, 2, temperature=2.0), torch.sigmoid(torch.tensor([1.0, -0.5])))
    loss, bce, text = wm_loss(p, torch.tensor([1, 0]), torch.tensor([3.0, 1.0]), lambda_text=0.2)
    expected_bce = -(np.log(1 / (1 + np.exp(-2.0))) + np.log(1 - 1 / (1 + np.exp(1.0)))) / 2
    assert bce.item() == pytest.approx(expected_bce, rel=1e-5)
    assert text.item() == pytest.approx(2.0)
    assert loss.item() == pytest.approx(expected_bce + 0.4, rel=1e-5)


@pytest.fixture(scope="module")
def iphyre_request():
    env = registry().make_environment("iphyre")
    task = env.task_ids("test")[0]
    env.reset(options={"task_id": task})
    obs = env.observation
    small = Observation(image=obs.image[::10, ::10].copy(), annotated=obs.annotated[::10, ::10].copy(), text=obs.text)
    return DecisionRequest(env="iphyre", task_id=task, protocol=env.protocol, observation=small, attempt=1, seed=0)


def test_random_model_replies_are_counted_failures_with_the_neutral_score(tiny_model_path, iphyre_request):
    wm = HFWorldModel(str(tiny_model_path), max_new_tokens=8)
    queries = [WorldModelQuery(request=iphyre_request, action_text='[{"time": 1.0, "index": 0}]', temperature=t, seed=i)
               for i, t in enumerate([0.0, 0.5, 1.0])]
    predictions = wm.predict(queries)
    assert [p.failed for p in predictions] == [True] * 3
    assert {p.p_succ for p in predictions} == {NEUTRAL_P_SUCC}
    assert "unusable reply" in predictions[0].text
    assert (wm.queries, wm.failures) == (3, 3)


@pytest.fixture(scope="module")
def curated(tmp_path_factory, iphyre_request):
    """A two-example dataset in the curated format (icprl-wm-v1), one solving and one failing action."""
    data = tmp_path_factory.mktemp("wm-data")
    (data / "images").mkdir()
    Image.fromarray(iphyre_request.observation.image).save(data / "images" / "initial.png")
    Image.fromarray(iphyre_request.observation.annotated).save(data / "images" / "annotated.png")
    (data / "manifest.json").write_text(json.dumps({"format": "icprl-wm-v1"}))
    rows = []
    for i, (action, label) in enumerate([('[{"time": 1.0, "index": 0}]', 1), ('[{"time": 9.0, "index": 1}]', 0)]):
        rows.append(json.dumps({
            "id": str(i), "env": "iphyre", "task_id": iphyre_request.task_id, "action_text": action, "label": label,
            "progress": float(label), "events": [], "annotation": "ok" if label else "no",
            "observation_text": iphyre_request.observation.text, "initial": "images/initial.png",
            "annotated": "images/annotated.png", "frames": [],
        }))
    (data / "examples.jsonl").write_text("\n".join(rows) + "\n")
    return data


def test_usable_replies_give_the_label_probability_which_spreads_with_the_sampled_text(tiny_model_path,
                                                                                       iphyre_request):
    wm = HFWorldModel(str(tiny_model_path))
    query = WorldModelQuery(request=iphyre_request, action_text='[{"time": 1.0, "index": 0}]', temperature=0.5)
    replies = [format_reply("the block is removed and the ball rolls off", 1), format_reply("nothing moves", 0),
               '```json\n{"prediction": "ok", "p_succ": 0.3}\n```', "not json"]
    predictions = wm.read_replies([query] * 4, replies)
    assert [p.failed for p in predictions] == [False, False, False, True]
    usable = [p.p_succ for p in predictions[:3]]
    assert all(0.0 < p < 1.0 for p in usable)
    assert np.std(usable) > 0  # what lcb penalizes: p̂ depends on the sampled prediction text
    assert predictions[1].text == "nothing moves"
    hotter = wm.read_replies([query.model_copy(update={"temperature": 1.0})], replies[:1])[0].p_succ
    assert hotter != predictions[0].p_succ  # and on τ
    written = HFWorldModel(str(tiny_model_path), p_succ_from="written").read_replies([query], replies[2:3])
    assert written[0].p_succ == 0.3


def test_training_lowers_the_loss_and_saves_a_loadable_world_model(tiny_model_path, curated, tmp_path):
    figures = train_world_model(curated, tmp_path / "wm", model=str(tiny_model_path), epochs=3, lr=3e-3,
                                batch_size=2)
    assert figures["examples"] == 2 and figures["steps"] == 3 and figures["lambda_text"] == 0.2
    assert figures["loss_last"] < figures["loss_first"]
    assert (tmp_path / "wm" / "model.safetensors").exists()
    assert json.loads((tmp_path / "wm" / "training.json").read_text())["figures"] == figures
    assert HFWorldModel(str(tmp_path / "wm")).success_id is not None


def test_trainer_refuses_bad_options(curated, tmp_path):
    with pytest.raises(ValueError, match="model=PATH"):
        train_world_model(curated, tmp_path)
    with pytest.raises(ValueError, match="unknown"):
        train_world_model(curated, tmp_path, model="x", learning_rate=1)
