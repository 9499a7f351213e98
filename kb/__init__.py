"""TraceKB engine: the embedded, journaled, three-valued knowledge base."""

from .errors import QueryError
from .knowledge_base import Ask, KnowledgeBase

__all__ = ["Ask", "KnowledgeBase", "QueryError"]
