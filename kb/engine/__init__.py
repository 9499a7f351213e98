"""The engine: `KnowledgeBase` over embedded SWI-Prolog (kb/prolog/), journaled by the trail."""

from .knowledge_base import Ask, KnowledgeBase, PreparedAsk

__all__ = ["Ask", "KnowledgeBase", "PreparedAsk"]
