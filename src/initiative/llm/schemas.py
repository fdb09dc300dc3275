"""The paper's response formats (appendix "LLM Prompts"), as the ``json_schema`` objects sent with ``strict: true``."""

from __future__ import annotations

from typing import Sequence

HUMAN_DECISION = {
    "name": "human_decision_observe_redirect",
    "strict": True,
    "schema": {
        "type": "object",
        "additionalProperties": False,
        "required": ["decision", "rationale"],
        "properties": {
            "decision": {"type": "string", "enum": ["undo", "allow", "redirect"]},
            "rationale": {"type": "string"},
        },
    },
}


def predict_relocations(objects: Sequence[str], destinations: Sequence[str]) -> dict:
    """The Plain LLM baseline's format; the enums are the household's object and location class names."""
    return {
        "name": "predict_relocations",
        "strict": True,
        "schema": {
            "type": "object",
            "additionalProperties": False,
            "required": ["predictions"],
            "properties": {
                "predictions": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "additionalProperties": False,
                        "required": ["object", "destination"],
                        "properties": {
                            "object": {"type": "string", "enum": list(objects)},
                            "destination": {"type": "string", "enum": list(destinations)},
                        },
                    },
                }
            },
        },
    }
