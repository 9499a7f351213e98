"""What the sync and async clients share: request bodies, reply parsing, error mapping."""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import urllib.parse
from collections.abc import Mapping
from typing import Any, Literal

import httpx

from .errors import CONNECTION_ERROR, TIMEOUT, KBError
from .values import timestamp, to_json

#: Transport failures after which the request certainly did not reach the server.
NOT_SENT = (httpx.ConnectError, httpx.ConnectTimeout, httpx.PoolTimeout, httpx.UnsupportedProtocol)


def headers(token: str | None) -> dict[str, str]:
    out = {"Accept": "application/json", "User-Agent": "tracekb-client"}
    if token is not None:
        out["Authorization"] = f"Bearer {token}"
    return out


def quote(segment: str) -> str:
    """`segment` as one path segment (a token name may hold `/`, spaces, ...)."""
    return urllib.parse.quote(segment, safe="")


def token_body(**fields: Any) -> dict[str, Any]:
    """A token request's body: the fields that are not None."""
    return {k: v for k, v in fields.items() if v is not None}


def tell_body(query: str, reason: str | None) -> dict[str, Any]:
    body: dict[str, Any] = {"query": query}
    if reason is not None:
        body["reason"] = reason
    return body


def as_of_value(as_of: float | str | dt.datetime | None) -> float | str | None:
    """An as-of time as the API takes it: Unix seconds or RFC 3339 with its offset.

    One the service would refuse (no offset, a naive `datetime`, not a time) raises the
    `KBError` it would reply, 400 `domain_error` or `type_error`, before anything is sent."""
    if as_of is None:
        return None
    try:
        timestamp(as_of)
    except TypeError as exc:
        raise KBError(400, "type_error", str(exc)) from None
    except ValueError as exc:
        raise KBError(400, "domain_error", str(exc)) from None
    return as_of.astimezone(dt.timezone.utc).isoformat() if isinstance(as_of, dt.datetime) else as_of


#: What an ask explains: nothing (False), the decisive atoms (True), or every missing atom ("all").
Explain = bool | Literal["all"]


def ask_body(query: str, limit: int, as_of: float | str | dt.datetime | None, explain: Explain,
             min_tx: int | None = None, bindings: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """An ask's body; a `bindings` value that is not data (`values.to_json`) raises the service's
    `KBError` 400 `type_error` before anything is sent."""
    if not (isinstance(explain, bool) or explain == "all"):
        raise KBError(400, "type_error", f'explain must be true, false or "all", not {explain!r}')
    body: dict[str, Any] = {"query": query, "limit": limit, "explain": explain}
    if as_of is not None:
        body["as_of"] = as_of_value(as_of)
    if min_tx is not None:
        body["min_tx"] = min_tx
    if bindings:
        try:
            body["bindings"] = {str(name): to_json(value) for name, value in bindings.items()}
        except TypeError as exc:
            raise KBError(400, "type_error", str(exc)) from None
    return body


def report_query(explain: Explain) -> str:
    """The query string of `GET /neems/{id}/report`: `?explain=all` for the full explanations."""
    return "?explain=all" if explain == "all" else ""


def as_of_params(as_of: float | str | dt.datetime | None) -> dict[str, Any]:
    """The `as_of` query parameter of a NEEM read, if any."""
    return {} if as_of is None else {"as_of": as_of_value(as_of)}


def stored_blob(response: httpx.Response, blob: Any) -> str:
    """The SHA-256 the KB stored a blob under; a `KBError` unless it is the blob's own."""
    name = response.json().get("sha256")
    if name != blob.sha256:
        raise KBError(response.status_code, "integrity_error", f"the KB stored the blob as {name!r}, not {blob.sha256}")
    return name


def blob_content(response: httpx.Response, sha256: str) -> bytes:
    """A fetched blob's bytes; a `KBError` when they do not match their name."""
    if hashlib.sha256(response.content).hexdigest() != sha256:
        raise KBError(response.status_code, "integrity_error", f"blob {sha256}: the content does not match its name")
    return response.content


def error_from_exception(exc: httpx.RequestError) -> KBError:
    """A transport failure as a `KBError` with `status=None`."""
    kind = TIMEOUT if isinstance(exc, httpx.TimeoutException) else CONNECTION_ERROR
    return KBError(None, kind, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)


def error_from_response(response: httpx.Response) -> KBError:
    """A non-2xx reply as a `KBError`, with the server's type and message when it sent them."""
    try:
        error = response.json()["error"]
        return KBError(response.status_code, str(error["type"]), str(error["message"]))
    except (ValueError, KeyError, TypeError):
        text = response.text.strip()[:500] or response.reason_phrase
        return KBError(response.status_code, "http_error", text)


def reply(response: httpx.Response) -> dict[str, Any]:
    """The JSON object of a 2xx reply; anything else raises `KBError`."""
    if not response.is_success:
        raise error_from_response(response)
    try:
        body = response.json()
    except json.JSONDecodeError as exc:
        raise KBError(response.status_code, "http_error", f"reply is not JSON: {exc}") from None
    if not isinstance(body, dict):
        raise KBError(response.status_code, "http_error", "reply is not a JSON object")
    return body
