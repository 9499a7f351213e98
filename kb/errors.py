"""The exceptions TraceKB's server side raises on purpose, each with a message for the user.

    TraceKBError           base class: catch it to handle every refusal at once
     +-- QueryError        a query or change the engine refused; `type` is the kind of error
     |    |                (`syntax_error`, `existence_error`, `time_limit_exceeded`, ...),
     |    |                exactly as HTTP replies carry it
     |    +-- NotFound     a named thing (an episode, an evidence blob) that does not exist
     +-- AuditError        a backup, restore or audit bundle that cannot be made
     +-- CheckpointError   a checkpoint note that is malformed or whose signature does not verify
     +-- IntegrityError    a journal a follower reads that does not verify (`seq` names the entry)

The client distribution cannot import this module; its errors are `tracekb.client.KBError`,
which carries the same `type` from an HTTP reply.
"""

from __future__ import annotations


class TraceKBError(Exception):
    """Base class of the errors above."""


class QueryError(TraceKBError):
    """A query or change the knowledge base refused.

    `type` is the kind of the Prolog error term (`syntax_error`,
    `instantiation_error`, `existence_error`, `permission_error`,
    `time_limit_exceeded`, ...), exactly as HTTP replies carry it.
    """

    def __init__(self, type: str, message: str) -> None:
        super().__init__(f"{type}: {message}")
        self.type = type
        self.message = message

    def to_dict(self) -> dict:
        return {"error": {"type": self.type, "message": self.message}}


class NotFound(QueryError):
    """A named thing (an episode, an evidence blob) that does not exist: `existence_error`, HTTP 404."""

    def __init__(self, message: str) -> None:
        super().__init__("existence_error", message)


class AuditError(TraceKBError):
    """A backup, restore or bundle that cannot be made; the message is one line for the user."""


class CheckpointError(TraceKBError):
    """A checkpoint note that is malformed or whose signature does not verify."""


class IntegrityError(TraceKBError):
    """A journal a follower reads that does not verify: an entry whose content does not match
    its stored leaf hash, a gap, or a checkpoint whose signature or root is wrong.  `seq` is
    the entry (or the checkpoint's size) it names."""

    def __init__(self, seq: int, message: str) -> None:
        super().__init__(message)
        self.seq = seq
        self.message = message
