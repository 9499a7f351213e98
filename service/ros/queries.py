"""rosprolog's query protocol over a backend, without ROS: open, next solution, finish.

`Queries` is what the `<namespace>/query`, `/next_solution` and `/finish` services call.
Mode 0 evaluates the query when it is opened (an error gives `ok=false`); mode 1 evaluates
it at the first `next_solution` (an error gives `QUERY_FAILED`) and hands out its solutions
one per call.  The evaluator is three-valued and set-at-a-time, so mode 1 is one solution at
a time on the wire, not in the engine.  Any number of ids may be open at once; each
evaluation has the backend's time limit.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field
from typing import Any

from .backends import Backend, BackendError
from .encoding import TermSyntaxError, encode_solution, query_variables

ALL_AT_ONCE, INCREMENTAL = 0, 1
# PrologNextSolution's status constants.
NO_SOLUTION, WRONG_ID, QUERY_FAILED, OK = 0, 1, 2, 3


@dataclass
class _Query:
    text: str
    solutions: list[str] | None = None  # encoded, once evaluated
    error: str | None = None
    next: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)


class Queries:
    """The open queries of one node, by id."""

    def __init__(self, backend: Backend, limit: int) -> None:
        self.backend = backend
        self.limit = limit
        self._open: dict[str, _Query] = {}
        self._lock = threading.Lock()

    def query(self, mode: int, id: str, text: str) -> tuple[bool, str]:
        """Opens `id`; `(ok, message)`."""
        if mode not in (ALL_AT_ONCE, INCREMENTAL):
            return False, f"domain_error: mode must be 0 (all solutions) or 1 (one at a time), not {mode}"
        if not id:
            return False, "domain_error: the query id must not be empty"
        query = _Query(text)
        if mode == ALL_AT_ONCE:
            self._evaluate(query)
            if query.error is not None:
                return False, query.error
        with self._lock:
            if id in self._open:
                return False, f"permission_error: a query with id {id!r} is already open"
            self._open[id] = query
        return True, ""

    def next_solution(self, id: str) -> tuple[int, str]:
        """The next solution of `id`: `(status, solution)`."""
        with self._lock:
            query = self._open.get(id)
        if query is None:
            return WRONG_ID, ""
        with query.lock:  # one caller evaluates; a concurrent call for the same id waits for it
            if query.solutions is None and query.error is None:
                self._evaluate(query)
            if query.error is not None:
                return QUERY_FAILED, query.error
            assert query.solutions is not None
            if query.next >= len(query.solutions):
                return NO_SOLUTION, ""
            query.next += 1
            return OK, query.solutions[query.next - 1]

    def finish(self, id: str) -> None:
        """Closes `id`, or every open query for `*`; an unknown id is no error (as in rosprolog)."""
        with self._lock:
            if id == "*":
                self._open.clear()
            else:
                self._open.pop(id, None)

    def open_ids(self) -> list[str]:
        with self._lock:
            return list(self._open)

    def _evaluate(self, query: _Query) -> None:
        try:
            answer = self.backend.ask(query.text, self.limit, False)
            variables = query_variables(query.text)
            query.solutions = [encode_solution(s, variables) for s in answer["solutions"]]
        except BackendError as exc:
            query.error = f"{exc.type}: {exc.message}"
        except TermSyntaxError as exc:  # a value whose text this reader cannot take apart
            query.error = f"representation_error: {exc}"


def answer_json(answer: dict[str, Any]) -> tuple[str, str, str]:
    """`tracekb/ask`'s truth, solutions and explanation fields from an answer."""
    explanation = answer.get("explanation")
    return (answer["truth"], json.dumps(answer["solutions"], ensure_ascii=False),
            "" if explanation is None else json.dumps(explanation, ensure_ascii=False))
