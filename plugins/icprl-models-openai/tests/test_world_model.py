"""The `openai` world model: reading replies robustly, temperatures per query, unusable replies counted, not raised."""

from __future__ import annotations

import pytest
from openai_scripted_server import Step, completion

from icprl_core.models import WorldModelQuery
from icprl_core.prompting import wm_prompt
from icprl_models_openai.messages import from_messages
from icprl_models_openai.prediction import NEUTRAL_P_SUCC, parse_prediction
from icprl_models_openai.world_model import OpenAIWorldModel


@pytest.mark.parametrize(
    "reply, p_succ, text",
    [
        ('{"prediction": "the ball lands short", "p_succ": 0.25}', 0.25, "the ball lands short"),
        ('Thinking...\n```json\n{"prediction": "it hits", "p_succ": 1}\n```\nDone.', 1.0, "it hits"),
        ('Draft {"p_succ": 0.9, "prediction": "a"} then final {"prediction": "b", "P_SUCC": "0.4"}', 0.4, "b"),
        ('{"prediction": "likely", "p_succ": "70%"}', 0.7, "likely"),
        ('{"p_succ": 0.0}', 0.0, '{"p_succ": 0.0}'),
        ('{"prediction": "the ball rolls right and the green ball falls", "p_succ": 0.35', 0.35, None),  # cut off
        ('{"outer": {"p_succ": 0.6}}', 0.6, None),
    ],
)
def test_usable_replies_are_read(reply, p_succ, text):
    prediction = parse_prediction(reply)
    assert not prediction.failed and prediction.p_succ == pytest.approx(p_succ)
    assert prediction.text == (text if text is not None else reply)


@pytest.mark.parametrize(
    "reply, reason",
    [
        ("", "empty reply"),
        (None, "empty reply"),
        ("I think it will probably work.", "no JSON object with p_succ"),
        ('{"prediction": "works"}', "no JSON object with p_succ"),
        ('{"prediction": "works", "p_succ": 1.5}', "outside"),
        ('{"prediction": "works", "p_succ": -0.1}', "outside"),
        ('{"prediction": "works", "p_succ": "high"}', "not a number"),
        ('{"prediction": "works", "p_succ": true}', "not a number"),
        ('{"prediction": "works", "p_succ": null}', "not a number"),
        ('{"prediction": "works", "p_succ": NaN}', "not a finite number"),
        ('{"prediction": "works", "p_succ": 80}', "outside"),
    ],
)
def test_unusable_replies_are_failed_predictions_with_the_neutral_score(reply, reason):
    prediction = parse_prediction(reply)
    assert prediction.failed and prediction.p_succ == NEUTRAL_P_SUCC
    assert reason in prediction.text


def _queries(toss_request, temperatures):
    return [WorldModelQuery(request=toss_request, action_text="Angle: 45, Power: 3", temperature=t, seed=7 + i)
            for i, t in enumerate(temperatures)]


def test_each_query_is_asked_at_its_temperature_for_strict_json(scripted, toss_request):
    server = scripted(reply=lambda body: Step(body=completion([f'{{"prediction": "x", "p_succ": {body["temperature"]}}}'])))
    model = OpenAIWorldModel(base_url=server.url, model="tiny", cache=False)
    queries = _queries(toss_request, [0.1, 0.55, 1.0])
    predictions = model.predict(queries)
    assert [p.p_succ for p in predictions] == [0.1, 0.55, 1.0]
    bodies = sorted(server.bodies, key=lambda b: b["seed"])
    assert [(b["temperature"], b["seed"]) for b in bodies] == [(0.1, 7), (0.55, 8), (1.0, 9)]
    assert all(b["response_format"] == {"type": "json_object"} and "n" not in b for b in bodies)
    sent, expected = from_messages(bodies[0]["messages"]), wm_prompt(queries[0])
    assert sent.text == expected.text and "Angle: 45, Power: 3" in sent.text and len(sent.images) == 2


def test_unusable_replies_are_counted_and_the_batch_goes_on(scripted, toss_request, caplog):
    replies = iter(['{"prediction": "ok", "p_succ": 0.8}', "no idea", '{"p_succ": "maybe"}'])
    server = scripted(reply=lambda body: Step(body=completion([next(replies)])))
    model = OpenAIWorldModel(base_url=server.url, model="tiny", cache=False, concurrency=1, json_mode=False)
    predictions = model.predict(_queries(toss_request, [0.2, 0.4, 0.6]))
    assert [p.failed for p in predictions] == [False, True, True]
    assert [p.p_succ for p in predictions] == [0.8, NEUTRAL_P_SUCC, NEUTRAL_P_SUCC]
    assert (model.predictions, model.failures) == (3, 2)
    assert "response_format" not in server.bodies[0]
    assert "2 unusable replies" in caplog.text


def test_the_temperature_can_be_left_out_for_models_that_refuse_it(scripted, toss_request):
    server = scripted(reply=lambda body: Step(body=completion(['{"prediction": "x", "p_succ": 0.5}'])))
    OpenAIWorldModel(base_url=server.url, model="o3", cache=False, send_temperature=False, top_p=None).predict(
        _queries(toss_request, [0.3]))
    assert not {"temperature", "top_p"} & set(server.bodies[0])


def test_the_queries_of_one_decision_share_one_encoding_of_their_observation(scripted, toss_request, monkeypatch):
    from icprl_models_openai import messages

    encodings = []
    real = messages.png_data_url
    monkeypatch.setattr(messages, "png_data_url", lambda pixels: encodings.append(1) or real(pixels))
    server = scripted(reply=lambda body: Step(body=completion(['{"prediction": "x", "p_succ": 0.5}'])))
    OpenAIWorldModel(base_url=server.url, model="tiny", cache=False).predict(_queries(toss_request, [0.1] * 6))
    assert len(encodings) == 2 and len(server.bodies) == 6  # the raw and the annotated view, once each
    urls = {b["messages"][1]["content"][1]["image_url"]["url"] for b in server.bodies}
    assert len(urls) == 1
