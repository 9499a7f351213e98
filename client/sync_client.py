"""`KBClient`: the blocking client (httpx), with the durable outbox for recorded tells."""

from __future__ import annotations

import datetime as dt
import logging
import os
import threading
import time
from typing import Any

import httpx

from . import _http
from .errors import KBError
from .outbox import Outbox, default_path
from .results import AskResult, TellResult, TokenResult
from .retry import OfflineBackoff, RetryPolicy
from .tracing import Episode

log = logging.getLogger("tracekb.client")

OutboxArg = Outbox | str | os.PathLike[str] | None


def make_outbox(outbox: OutboxArg, url: str) -> Outbox:
    """An `Outbox` as given, at the given path, or at the default path for `url`."""
    if isinstance(outbox, Outbox):
        return outbox
    return Outbox(default_path(url) if outbox is None else outbox)


class KBClient:
    """A TraceKB HTTP client.

    - `tell`, `untell`, `ask`, `health`, `create_token` speak the contract directly and raise
      `KBError` for every failure. `ask` and `health` are retried (`retries` times, exponential
      backoff from `backoff` seconds) after transport failures and 429/502/503/504; the others
      only when the connection could not be opened, i.e. nothing was sent.
    - `record` is for facts that must not be lost: it stores the tell in the durable `outbox`
      first and then delivers the outbox in order; it never raises for an unreachable KB.
      `tell`/`untell` deliver the outbox first too, so the KB sees everything in call order.
    - `episode(name)` starts a traced episode (see `client.tracing`).

    `timeout` is in seconds, for each phase of a request (connect, write, read, pool); keep it
    above the server's query time limit (5 s by default) so that the server's 408 arrives first.
    `outbox` is an `Outbox`, a path, or `None` for `<user data dir>/tracekb/outbox-<hash of url>.sqlite`
    (created only when something is queued). Thread-safe; use as a context manager or `close()`.
    """

    def __init__(self, url: str, token: str | None = None, *, timeout: float = 10.0, retries: int = 2,
                 backoff: float = 0.1, outbox: OutboxArg = None, offline_retry: float = 1.0,
                 transport: httpx.BaseTransport | None = None) -> None:
        self.url = url
        self.timeout = timeout
        self.retry = RetryPolicy(retries=retries, backoff=backoff)
        self.outbox = make_outbox(outbox, url)
        self._offline = OfflineBackoff(first=offline_retry)
        self._lock = threading.RLock()
        self._http = httpx.Client(base_url=url, headers=_http.headers(token), timeout=timeout,
                                  transport=transport)

    # -- the contract -------------------------------------------------------------------

    def _request(self, method: str, path: str, body: dict[str, Any] | None = None, *,
                 idempotent: bool, retry: RetryPolicy | None = None) -> dict[str, Any]:
        policy = self.retry if retry is None else retry
        attempt = 0
        while True:
            try:
                try:
                    response = self._http.request(method, path, json=body)
                except httpx.RequestError as exc:
                    raise _http.error_from_exception(exc) from exc
                return _http.reply(response)
            except KBError as error:
                sent = not isinstance(error.__cause__, _http.NOT_SENT)
                if not policy.should_retry(attempt, error, idempotent=idempotent, sent=sent):
                    raise
            time.sleep(policy.delay(attempt))
            attempt += 1

    def tell(self, query: str, reason: str | None = None) -> TellResult:
        """`kb_project(query)`. Delivers the outbox first; raises `KBError` if it cannot (nothing is sent then)."""
        return self._change("/tell", query, reason)

    def untell(self, query: str, reason: str | None = None) -> TellResult:
        """`kb_unproject(query)`, after the outbox, like `tell`."""
        return self._change("/untell", query, reason)

    def _change(self, path: str, query: str, reason: str | None) -> TellResult:
        with self._lock:
            if self.outbox.pending():
                self._deliver(budget=None)
            body = self._request("POST", path, _http.tell_body(query, reason), idempotent=False)
        return TellResult.from_json(body)

    def ask(self, query: str, limit: int = 100, as_of: float | str | dt.datetime | None = None,
            explain: bool = False) -> AskResult:
        """`kb_call(query)`: at most `limit` solutions, as the KB knew it at `as_of` (Unix seconds, RFC 3339, datetime)."""
        body = self._request("POST", "/ask", _http.ask_body(query, limit, as_of, explain), idempotent=True)
        return AskResult.from_json(body)

    def health(self) -> dict[str, Any]:
        """`GET /health`: `{"status": "ok"}` when the service is ready."""
        return self._request("GET", "/health", idempotent=True)

    def create_token(self, name: str, role: str) -> TokenResult:
        """A new token for `role` (`controller`, `auditor` or `admin`); needs an admin token."""
        body = self._request("POST", "/tokens", {"name": name, "role": role}, idempotent=False)
        return TokenResult.from_json(body)

    # -- the outbox -----------------------------------------------------------------------

    def queue(self, query: str, reason: str | None = None, *, kind: str = "tell") -> int:
        """Store a tell (or untell) in the outbox without trying to deliver it; returns its sequence number."""
        return self.outbox.append(kind, query, reason)

    def record(self, query: str, reason: str | None = None, *, kind: str = "tell") -> bool:
        """Queue a self-contained, idempotent tell and deliver the outbox in order.

        Never raises `KBError`: when the KB is unreachable (or answers 5xx, 401, 403, 408, 429)
        the tell stays queued and, for `offline_retry` seconds (doubling while the KB stays
        down), further calls queue without touching the network. A call blocks at most for
        about twice `timeout`. Returns True when nothing is left undelivered.
        """
        with self._lock:
            self.queue(query, reason, kind=kind)
            if self._offline.waiting():
                return False
            try:
                self._deliver(budget=self.timeout)
            except KBError:
                return False
            return self.outbox.pending() == 0

    def flush(self) -> int:
        """Deliver every queued tell, oldest first; returns how many the KB acknowledged.

        Raises `KBError` (and keeps the rest queued) when the KB is unreachable or refuses
        for a transient reason; a tell the KB refuses as malformed is moved to
        `outbox.rejected()` and delivery goes on.
        """
        with self._lock:
            return self._deliver(budget=None)

    def pending(self) -> int:
        """Number of queued, undelivered tells."""
        return self.outbox.pending()

    def _deliver(self, budget: float | None) -> int:
        deadline = None if budget is None else time.monotonic() + budget
        delivered = 0
        no_retry = RetryPolicy(retries=0)
        while entries := self.outbox.peek():
            for entry in entries:
                if deadline is not None and time.monotonic() >= deadline:
                    return delivered
                try:
                    self._request("POST", "/" + entry.kind, _http.tell_body(entry.query, entry.reason),
                                  idempotent=False, retry=no_retry)
                except KBError as error:
                    if error.transient:
                        self._offline.failed()
                        raise
                    log.warning("the KB refused queued %s #%d (%s); kept in outbox.rejected()",
                                entry.kind, entry.seq, error)
                    self.outbox.reject(entry, error)
                    continue
                self.outbox.remove(entry.seq)
                delivered += 1
        self._offline.succeeded()
        return delivered

    # -- tracing and lifetime -------------------------------------------------------------

    def episode(self, name: str) -> Episode:
        """A traced episode; use as `with client.episode("sterility-test-42") as ep:`."""
        return Episode(self, name)

    def close(self) -> None:
        """Close the HTTP connections and the outbox file (queued tells stay in it)."""
        self._http.close()
        self.outbox.close()

    def __enter__(self) -> KBClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
