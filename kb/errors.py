"""The one exception type of the engine API."""

from __future__ import annotations


class QueryError(Exception):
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
