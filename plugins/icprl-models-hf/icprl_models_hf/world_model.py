"""The `hf` world model: a local VLM asked the env's WM prompt, answering strict JSON with a prediction and p_succ.

The reported p_succ, and the quantity its training fits (`icprl_models_hf.wm_training`), is the model's probability
of the success label against the failure label at the first character of the JSON `p_succ` value, at temperature τ:

    p̂_succ(τ) = σ((z_"1" − z_"0") / τ),   the logits z read after the reply's own `..."p_succ": ` prefix.

The prediction text before it is sampled at τ, so p̂ varies between samples (the spread the `lcb` strategy
penalizes) as the paper's sampled JSON does, and it is differentiable, so BCE can train it. Temperature 0 decodes the
text greedily and reads p̂ at τ = 1. `p_succ_from="written"` reports the number the model wrote instead (for
zero-shot use of an untrained instruct model). A reply without a usable JSON object is a counted failure with the
neutral p_succ 0.5. Each prediction carries its token counts (prompt and generated tokens; the forward pass that
reads p̂ is not counted), with a cost when `price_in`/`price_out` (USD per million tokens) are given.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from icprl_core.models import Prediction, Usage, WorldModelQuery
from icprl_core.prompting import wm_prompt
from icprl_core.validation import untrusted_json
from icprl_models_hf.chat import BadOption, ChatModel, Encoded

NEUTRAL_P_SUCC = 0.5
SUCCESS_LABEL, FAILURE_LABEL = "1", "0"
_FENCED = re.compile(r"```(?:json)?\s*(\{.*?\})\s*```", re.DOTALL)
_VALUE = re.compile(r'"p_succ"\s*:\s*')


class UnusableReply(ValueError):
    """A world-model reply without a JSON object holding a string `prediction` and a number `p_succ` in [0, 1]."""


@dataclass(frozen=True)
class ParsedReply:
    prediction: str
    written_p_succ: float
    value_at: int  # where the p_succ value starts in the reply: the label is read there


def format_reply(prediction: str, label: int) -> str:
    """The reply a trained world model writes: the WM templates' ```json block, p_succ 1.0 or 0.0 from the label."""
    body = json.dumps({"prediction": prediction, "p_succ": float(label)})
    return f"```json\n{body}\n```"


def parse_reply(reply: str) -> ParsedReply:
    """The JSON object of a reply (a ```json block, else the first {...}); `UnusableReply` says what is missing."""
    fenced = _FENCED.search(reply)
    if fenced:
        start, text = fenced.start(1), fenced.group(1)
    else:
        start = reply.find("{")
        end = reply.rfind("}")
        if start < 0 or end < start:
            raise UnusableReply("no JSON object in the reply")
        text = reply[start:end + 1]
    try:
        obj = untrusted_json(text)
    except json.JSONDecodeError as exc:
        raise UnusableReply(f"the JSON object does not parse: {exc.msg}") from None
    except ValueError as exc:  # too deep, or an integer past Python's digit limit
        raise UnusableReply(f"the JSON object does not parse: {str(exc).splitlines()[0][:120]}") from None
    if not isinstance(obj, dict):
        raise UnusableReply("the JSON is not an object")
    prediction, p = obj.get("prediction"), obj.get("p_succ")
    if not isinstance(prediction, str):
        raise UnusableReply('no string "prediction"')
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
        raise UnusableReply(f'"p_succ" is not a number in [0, 1]: {p!r}')
    value = None
    for value in _VALUE.finditer(text):
        pass  # json.loads keeps the last duplicate key, and so does this
    return ParsedReply(prediction=prediction, written_p_succ=float(p), value_at=start + value.end())


def label_token_ids(tokenizer) -> tuple[int, int]:
    """The single tokens of the success and failure labels; a tokenizer that splits them cannot carry p̂."""
    ids = []
    for label in (SUCCESS_LABEL, FAILURE_LABEL):
        tokens = tokenizer(label, add_special_tokens=False)["input_ids"]
        if len(tokens) != 1:
            raise ValueError(f"the tokenizer splits the label {label!r} into {len(tokens)} tokens")
        ids.append(tokens[0])
    return ids[0], ids[1]


def label_probability(
    logits: torch.Tensor, success_id: int, failure_id: int, temperature: float | torch.Tensor = 1.0
) -> torch.Tensor:
    """p̂_succ = σ((z_success − z_failure)/τ) from next-token logits (..., vocab); differentiable."""
    return torch.sigmoid((logits[..., success_id] - logits[..., failure_id]) / temperature)


class HFWorldModel:
    uses_images = True

    def __init__(
        self,
        model: str,
        device: str = "cpu",
        dtype: str = "float32",
        max_new_tokens: int = 128,
        top_p: float = 1.0,
        p_succ_from: str = "label",
        max_context: int | None = None,
        batch_size: int | None = None,
        price_in: float | None = None,
        price_out: float | None = None,
    ) -> None:
        if p_succ_from not in ("label", "written"):
            raise BadOption(f"p_succ_from must be 'label' or 'written', got {p_succ_from!r}")
        self.chat = ChatModel(model, device=device, dtype=dtype, max_context=max_context)
        self.success_id, self.failure_id = label_token_ids(self.chat.tokenizer)
        self.max_new_tokens = int(max_new_tokens)
        self.top_p = float(top_p)
        self.p_succ_from = p_succ_from
        self.batch_size = int(batch_size) if batch_size else None
        self.prices = (price_in, price_out)
        self.queries = 0
        self.failures = 0

    def predict(self, queries: Sequence[WorldModelQuery]) -> list[Prediction]:
        step = self.batch_size or max(1, len(queries))
        out: list[Prediction] = []
        for at in range(0, len(queries), step):
            out += self._predict(queries[at:at + step])
        return out

    def _predict(self, queries: Sequence[WorldModelQuery]) -> list[Prediction]:
        prompts = [wm_prompt(q) for q in queries]
        encoded = [self.chat.encode(p, reserve=self.max_new_tokens + 1) for p in prompts]
        replies = self.chat.generate_ids(
            prompts,
            n=1,
            temperature=[q.temperature for q in queries],
            top_p=self.top_p,
            max_new_tokens=self.max_new_tokens,
            seeds=[q.seed for q in queries],
            encoded=encoded,
        )
        texts = [self.chat.tokenizer.decode(r[0], skip_special_tokens=True) for r in replies]
        predictions = [
            p.model_copy(update={"usage": Usage(tokens_in=len(e.ids), tokens_out=len(r[0])).priced(*self.prices)})
            for p, e, r in zip(self.read_replies(queries, texts, encoded), encoded, replies)
        ]
        self.queries += len(queries)
        self.failures += sum(p.failed for p in predictions)
        return predictions

    def read_replies(
        self, queries: Sequence[WorldModelQuery], texts: Sequence[str], encoded: Sequence[Encoded] | None = None
    ) -> list[Prediction]:
        """Predictions from the replies to the queries: p̂ read after each usable reply's `"p_succ": ` prefix."""
        encoded = encoded or [self.chat.encode(wm_prompt(q), reserve=self.max_new_tokens + 1) for q in queries]
        parsed: dict[int, ParsedReply] = {}
        predictions: list[Prediction | None] = [None] * len(queries)
        for i, text in enumerate(texts):
            try:
                parsed[i] = parse_reply(text)
            except UnusableReply as exc:
                predictions[i] = Prediction(p_succ=NEUTRAL_P_SUCC, text=f"unusable reply ({exc}): {text[:200]}",
                                            failed=True)
        if parsed and self.p_succ_from == "label":
            ids = list(parsed)
            prefixes = [self.chat.reply_ids(texts[i][:parsed[i].value_at], finished=False) for i in ids]
            with torch.no_grad():
                logits = self.chat.model(**self.chat.collate([encoded[i] for i in ids], prefixes)).logits[:, -1]
            temperatures = torch.tensor([queries[i].temperature or 1.0 for i in ids], device=logits.device)
            p = label_probability(logits.float(), self.success_id, self.failure_id, temperatures)
            for i, value in zip(ids, p.tolist()):
                predictions[i] = Prediction(p_succ=min(1.0, max(0.0, value)), text=parsed[i].prediction)
        for i, reply in parsed.items():
            if predictions[i] is None:
                predictions[i] = Prediction(p_succ=reply.written_p_succ, text=reply.prediction)
        return predictions  # type: ignore[return-value]
