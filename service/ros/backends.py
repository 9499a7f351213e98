"""What the ROS node asks and tells through: an embedded store or a running service.

Both give answers in the HTTP API's JSON encoding and raise `BackendError(type, message)`,
so that the ROS layer above does not care which one it has.  This module imports no ROS,
so that a ROS 2 node can share it.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any, Protocol

_JOURNAL_ENTRIES = re.compile(r"^tracekb_journal_entries\s+(\S+)$", re.MULTILINE)


class BackendError(Exception):
    """A refused ask or change: `type` is the error kind (`syntax_error`, `permission_error`, ...)."""

    def __init__(self, type: str, message: str) -> None:
        super().__init__(f"{type}: {message}")
        self.type = type
        self.message = message


class Backend(Protocol):
    def ask(self, query: str, limit: int, explain: bool, as_of: str | None = None) -> dict[str, Any]: ...
    def tx(self) -> int: ...
    def tx_at(self, as_of: str) -> int | None: ...
    def record(self, query: str) -> None: ...
    def tell(self, query: str, reason: str | None) -> dict[str, Any]: ...
    def untell(self, query: str, reason: str | None) -> dict[str, Any]: ...
    def close(self) -> None: ...


class LocalBackend:
    """An embedded `KnowledgeBase` over a data directory (its journal in `store`, a PostgreSQL
    URL, when given), acting as `actor` with `role`."""

    def __init__(self, data: str | None, ontologies: Iterable[str], rules: Iterable[str], *,
                 actor: str, role: str, read_only: bool, time_limit: float, store: str | None = None) -> None:
        from tracekb.kb.engine.knowledge_base import KnowledgeBase
        from tracekb.kb.errors import QueryError

        self._error = QueryError
        try:
            self.kb = KnowledgeBase(data_dir=data, ontologies=ontologies, rules=rules,
                                    read_only=read_only, time_limit=time_limit, store=store)
        except QueryError as exc:
            raise BackendError(exc.type, exc.message) from None
        self.actor, self.role = actor, role

    def ask(self, query: str, limit: int, explain: bool, as_of: str | None = None) -> dict[str, Any]:
        try:
            return self.kb.ask(query, limit=limit, explain=explain, as_of=as_of)
        except self._error as exc:
            raise BackendError(exc.type, exc.message) from None

    def tx(self) -> int:
        """The store's position: its newest transaction."""
        return self.kb.tx

    def tx_at(self, as_of: str) -> int | None:
        """The last transaction at or before `as_of` (0 before the first), from the journal's
        times; None for an in-memory store, which keeps no journal."""
        from tracekb.kb.engine.checks import parse_time

        if self.kb.data_dir is None:
            return None
        try:
            moment = parse_time(as_of)
        except self._error as exc:
            raise BackendError(exc.type, exc.message) from None
        low, high = 0, self.kb.tx  # transaction times only grow: the journal's clock is monotonic
        while low < high:
            middle = (low + high + 1) // 2
            if self.kb.entry(middle)["time"] <= moment:
                low = middle
            else:
                high = middle - 1
        return low

    def record(self, query: str) -> None:
        """A traced tell (`kb_project`), durable before it returns, as the node's actor."""
        self.tell(query, "traced by tracekb ros")

    def tell(self, query: str, reason: str | None) -> dict[str, Any]:
        return self._change(self.kb.tell, query, reason)

    def untell(self, query: str, reason: str | None) -> dict[str, Any]:
        return self._change(self.kb.untell, query, reason)

    def _change(self, change: Any, query: str, reason: str | None) -> dict[str, Any]:
        try:
            return change(query, reason=reason, actor=self.actor, role=self.role)
        except self._error as exc:
            raise BackendError(exc.type, exc.message) from None

    def close(self) -> None:
        self.kb.close()


class RemoteBackend:
    """A running `tracekb serve`, through `KBClient` under one token (whose role decides);
    `node` names the node's own outbox."""

    def __init__(self, url: str, token: str, time_limit: float, node: str = "tracekb") -> None:
        from tracekb.client import KBClient, KBError
        from tracekb.client.outbox import default_path

        self._error = KBError
        # One outbox per process (outbox.py: processes sharing one would each deliver an entry
        # once): the node's own, beside the robot's `<user data dir>/tracekb/outbox-<url hash>`.
        shared = default_path(url)
        outbox = shared.with_name(shared.name.replace("outbox-", f"outbox-ros-{node}-", 1))
        # The service enforces its own time limit; the client waits a little longer for it.
        self.client = KBClient(url, token, timeout=time_limit + 10.0, outbox=outbox)

    def ask(self, query: str, limit: int, explain: bool, as_of: str | None = None) -> dict[str, Any]:
        try:
            result = self.client.ask(query, limit=limit, explain=explain, as_of=as_of)
        except self._error as exc:
            raise BackendError(exc.type, exc.message) from None
        answer: dict[str, Any] = {"truth": result.truth,
                                  "solutions": [{k: _to_json(v) for k, v in s.items()} for s in result.solutions]}
        if result.explanation is not None:
            answer["explanation"] = result.explanation
        return answer

    def tx(self) -> int:
        """The service's position, from the `tracekb_journal_entries` gauge of `GET /metrics`
        (the HTTP API's only reader-visible view of it; an ask reply does not carry one)."""
        try:
            text = self.client._request_raw("GET", "/metrics").text
        except self._error as exc:
            raise BackendError(exc.type, exc.message) from None
        match = _JOURNAL_ENTRIES.search(text)
        if match is None:
            raise BackendError("system_error", "the service's /metrics has no tracekb_journal_entries")
        return int(float(match.group(1)))

    def tx_at(self, as_of: str) -> int | None:
        """None: the HTTP API gives a reader no transaction times."""
        return None

    def record(self, query: str) -> None:
        """A traced tell through the client's durable outbox, as `ep.traceable` records: queued
        and delivered in order, never lost while the service is away."""
        try:
            self.client.record(query)
        except self._error as exc:
            raise BackendError(exc.type, exc.message) from None

    def tell(self, query: str, reason: str | None) -> dict[str, Any]:
        return self._change(self.client.tell, query, reason)

    def untell(self, query: str, reason: str | None) -> dict[str, Any]:
        return self._change(self.client.untell, query, reason)

    def _change(self, change: Any, query: str, reason: str | None) -> dict[str, Any]:
        try:
            result = change(query, reason)
        except self._error as exc:
            raise BackendError(exc.type, exc.message) from None
        return {"ok": result.ok, "tx": result.tx, "bindings": {k: _to_json(v) for k, v in result.bindings.items()}}

    def close(self) -> None:
        """One more delivery of what is queued, then close. A `record` made while the client
        backs off from an outage only queues, so without this the node's last records (the
        episode's end among them) would wait for its next start although the service is back."""
        try:
            self.client.flush()
        except self._error:
            pass  # still away: the records stay in the outbox, delivered at the next start
        self.client.close()


def _to_json(value: Any) -> Any:
    """The inverse of `client.values.from_json`: the HTTP API's encoding again."""
    from tracekb.client.values import IRI, Term, TypedLiteral

    if isinstance(value, IRI):
        return {"@id": str(value)}
    if isinstance(value, TypedLiteral):
        return {"@value": value.value, "@type": value.datatype}
    if isinstance(value, Term):
        return {"term": value.text}
    if isinstance(value, list):
        return [_to_json(v) for v in value]
    return value
