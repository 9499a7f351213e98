"""TraceKB's server side: the engine and the wings around it.

    tracekb.kb.errors        the TraceKBError hierarchy
    tracekb.kb.files         durable writes, private files
    tracekb.kb.prolog_text   Python values as Prolog term text
    tracekb.kb.trail         the audit trail: journal, Merkle tree, checkpoints, verification
    tracekb.kb.owl           the ontology and rule-file compilers (OWL, SWRL)
    tracekb.kb.engine        KnowledgeBase: Prolog (kb/prolog/), recovery, snapshots
    tracekb.kb.neem          episodes, exports, the audit report, evidence blobs

trail and owl import neither Prolog nor the engine, so an offline verifier
(`tracekb.kb.trail.audit`) loads no libswipl.  That is also why `KnowledgeBase` and `Ask`
are imported from the engine only when asked for (`from tracekb.kb import KnowledgeBase`).
docs/ARCHITECTURE.md has the layering rules; tests/test_imports.py enforces them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import QueryError

if TYPE_CHECKING:
    from .engine.knowledge_base import Ask, KnowledgeBase, PreparedAsk

__all__ = ["Ask", "KnowledgeBase", "PreparedAsk", "QueryError"]


def __getattr__(name: str) -> Any:
    if name in ("Ask", "KnowledgeBase", "PreparedAsk"):
        from .engine import knowledge_base

        return getattr(knowledge_base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
