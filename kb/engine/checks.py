"""The checks a request's arguments pass before they reach Prolog: query text, times, explain.

They refuse with the `QueryError` the HTTP contract names (HTTP_API.md) what Prolog would
refuse less clearly or could not survive (deep nesting, NUL bytes).
"""

from __future__ import annotations

import re
from typing import Literal

from tracekb.kb.errors import QueryError

#: What an ask explains: nothing (False), the decisive atoms (True), or every missing atom ("all").
Explain = bool | Literal["all"]

MAX_NESTING = 1000
_BRACKETS = re.compile(r"[()\[\]{}]")


def parse_time(value: float | int | str) -> float:
    """Unix seconds from a number or an RFC 3339 string with its UTC offset (`client.values.timestamp`)."""
    # The clients check with the same function; imported here because the client package takes
    # half a second to import, which an engine that is never asked about the past need not pay.
    from tracekb.client.values import timestamp

    try:
        return timestamp(value)
    except TypeError as exc:
        raise QueryError("type_error", str(exc)) from None
    except ValueError as exc:
        raise QueryError("domain_error", str(exc)) from None


def nesting_depth(text: str) -> int:
    """The deepest bracket nesting in text (quotes not excluded: an over-estimate).

    Prolog's reader and writer recurse on the C stack per nesting level, so
    very deep terms are refused before they reach Prolog.
    """
    if text.count("(") + text.count("[") + text.count("{") <= MAX_NESTING:
        return 0
    depth = deepest = 0
    for match in _BRACKETS.finditer(text):
        if match.group() in "([{":
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


def check_reason(reason: str) -> None:
    """Refuses a reason that a journal cannot keep as text: one with a NUL character (PostgreSQL's
    text has none) or one that is not Unicode (a lone surrogate)."""
    try:
        reason.encode("utf-8")
    except UnicodeEncodeError as error:
        raise QueryError("syntax_error", f"reason is not Unicode text: {error.reason} at character {error.start}") \
            from None
    if "\x00" in reason:
        raise QueryError("syntax_error", "reason contains a NUL character")


def check_query(query: str, max_bytes: int) -> None:
    """Refuses query text that is not a string, over `max_bytes` UTF-8 bytes, with a NUL
    character or nested deeper than `MAX_NESTING` brackets."""
    if not isinstance(query, str):
        raise QueryError("type_error", "query must be a string")
    try:
        size = len(query.encode("utf-8"))
    except UnicodeEncodeError as error:
        raise QueryError("syntax_error", f"query text is not Unicode text: {error.reason} "
                         f"at character {error.start}") from None
    if size > max_bytes:
        raise QueryError("resource_error", f"query text exceeds {max_bytes} bytes")
    if "\x00" in query:
        # Prolog's C interface ends text at a NUL byte.
        raise QueryError("syntax_error", "query text contains a NUL character")
    if nesting_depth(query) > MAX_NESTING:
        raise QueryError("resource_error", f"query nests deeper than {MAX_NESTING} brackets")


def check_explain(explain: object) -> None:
    """`explain` is False, True or "all" (QUERY_LANGUAGE.md section 5)."""
    if not (isinstance(explain, bool) or explain == "all"):
        raise QueryError("type_error", f'explain must be true, false or "all", not {explain!r}')
