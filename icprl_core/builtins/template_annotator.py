"""The `template` annotator: world-model training text written from the simulator's own events.

The paper prompts a large VLM for grounding, the predicted chain reaction and a success/fail label, then has people
check it. Without such a VLM, the simulator knows what happened; this writes the same three parts from its events.
"""

from __future__ import annotations

from typing import Any

from icprl_core import hookimpl


class TemplateAnnotator:
    def annotate(self, example: dict[str, Any]) -> str:
        grounding = example.get("observation_text") or "The scene as shown."
        chain = " ".join(example.get("events") or []) or "Nothing notable happens."
        label = "Success" if example["label"] else "Fail"
        return f"Grounding: {grounding}\nWorld modeling: after {example['action_text']}, {chain}\nLabel: {label}"


@hookimpl
def icprl_register_annotators(register):
    register("template", TemplateAnnotator)
