"""TraceKB engine: the embedded, journaled, three-valued knowledge base."""

from .errors import QueryError
from .knowledge_base import KnowledgeBase

__all__ = ["KnowledgeBase", "QueryError"]
