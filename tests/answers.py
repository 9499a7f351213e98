"""Asking helpers shared by the reasoning tests."""

from __future__ import annotations

from typing import Any

from tracekb.kb import KnowledgeBase


def explained(kb: KnowledgeBase, query: str) -> dict[str, Any]:
    """The explained reply to `query`; the reply without an explanation must have the same
    truth (the evaluator prunes its search for undecided rule bodies then)."""
    reply = kb.ask(query, explain=True)
    assert kb.ask(query)["truth"] == reply["truth"], query
    return reply
