"""`tracekb/verify` without ROS: a goal's query, its answer and the transaction it was read at.

`verify` checks a goal, asks its query through a backend and pins the answer to one
transaction: the store's position is read before and after the ask, and the answer belongs
to that position when both agree (a change is applied and its position advanced under the
bridge's lock, which every ask takes too).  When changes keep landing during the ask, it is
asked again, up to `ATTEMPTS` times.  With `as_of` the answer is the store as it was at that
moment, which every later position gives alike; `tx` is then the last transaction at or
before that moment (-1 when the backend cannot say: an in-memory store keeps no journal, and
the HTTP API gives a reader no transaction times).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .backends import Backend, BackendError

CHECKS = {"feasible": "is_feasible", "successful": "is_successful", "functional": "is_functional"}
ATTEMPTS = 10
# A prefixed name as the query language reads it unquoted, or a full IRI (then quoted).
_PREFIXED = re.compile(r"[a-z][A-Za-z0-9_]*:[A-Za-z0-9_][A-Za-z0-9_.\-]*")
_FULL_IRI = re.compile(r"[A-Za-z][A-Za-z0-9+.\-]*:[^\s'\\\x00-\x1f]+")


@dataclass(frozen=True)
class Verdict:
    truth: str
    explanation: str  # JSON, "" unless asked
    tx: int
    query: str


def goal_query(action: str, check: str, query: str) -> str:
    """The query of a goal: `is_<check>(action)`, or the free `query` when `check` is empty.

    Raises `BackendError` (`domain_error`) for an unknown check, both or neither given, or an
    `action` that is not an IRI."""
    if not check:
        if not query.strip():
            raise BackendError("domain_error", "give a check (feasible, successful, functional) or a query")
        if action:
            raise BackendError("domain_error", "a free query takes no action IRI; name it in the query")
        return query
    if check not in CHECKS:
        raise BackendError("domain_error", f"check must be feasible, successful or functional, not {check!r}")
    if query:
        raise BackendError("domain_error", "give a check or a query, not both")
    if _PREFIXED.fullmatch(action):
        return f"{CHECKS[check]}({action})"
    if "://" in action and _FULL_IRI.fullmatch(action):
        return f"{CHECKS[check]}('{action}')"
    raise BackendError("domain_error", f"action must be an IRI (full, or prefix:local), not {action!r}")


def verify(backend: Backend, action: str, check: str, query: str, explain: bool, as_of: str,
           limit: int, feedback: Callable[[str, str, str], None]) -> Verdict:
    """The goal's answer; `feedback(stage, query, truth)` is called with "asking" before the
    ask and "answered" after it.  Raises `BackendError` for a bad goal or a refused ask."""
    text = goal_query(action, check, query)
    feedback("asking", text, "")
    if as_of:
        answer = backend.ask(text, limit, explain, as_of)
        position = backend.tx_at(as_of)
        feedback("answered", text, answer["truth"])
        return _verdict(answer, -1 if position is None else position, text)
    for _ in range(ATTEMPTS):
        before = backend.tx()
        answer = backend.ask(text, limit, explain)
        if backend.tx() == before:
            break
    else:
        raise BackendError("resource_error", f"the store changed during each of {ATTEMPTS} reads; ask again")
    feedback("answered", text, answer["truth"])
    return _verdict(answer, before, text)


def _verdict(answer: dict[str, Any], tx: int, query: str) -> Verdict:
    explanation = answer.get("explanation")
    return Verdict(answer["truth"], "" if explanation is None else json.dumps(explanation, ensure_ascii=False),
                   tx, query)
