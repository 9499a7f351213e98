"""`KBClient`: the blocking client (httpx), with the durable outbox for recorded tells."""

from __future__ import annotations

import datetime as dt
import logging
import os
import threading
import time
from collections.abc import Mapping
from typing import Any

import httpx

from . import _http
from .blobs import Blob, spool_for
from .errors import KBError
from .outbox import Outbox, default_path
from .results import AskResult, SignerInfo, TellResult, TokenInfo, TokenResult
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
        self.blobs = spool_for(self.outbox.path)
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
            explain: _http.Explain = False, min_tx: int | None = None, *,
            bindings: Mapping[str, Any] | None = None) -> AskResult:
        """`kb_call(query)`: at most `limit` solutions, as the KB knew it at `as_of`: Unix seconds, an RFC 3339
        time with its UTC offset or a `datetime` with a time zone (else `KBError` 400, nothing sent).  `explain=True`
        adds the facts and the decisive missing atoms behind the truth value, `explain="all"` every missing atom.
        `bindings` maps some of the query's variables to values (`IRI`, `str`, numbers, bools, `TypedLiteral`,
        lists of them), bound as data, never as query text: the service compiles a query text once and keeps it,
        so one text asked with many bindings is a prepared query (HTTP_API.md, `POST /ask`).
        `min_tx` (a tell's `tx`): read your writes on a replica, which answers once it has applied it."""
        body = self._request("POST", "/ask", _http.ask_body(query, limit, as_of, explain, min_tx, bindings), idempotent=True)
        return AskResult.from_json(body)

    def health(self) -> dict[str, Any]:
        """`GET /health`: `{"status": "ok", "gmp": bool}` when the service is ready."""
        return self._request("GET", "/health", idempotent=True)

    def probe(self, method: str, path: str, body: dict[str, Any] | None = None) -> dict[str, Any] | None:
        """One idempotent request without retries, for checks that must never hold the robot up:
        None while the client waits out an unreachable KB (see `record`), or when this request
        finds it unreachable (which starts that wait); `KBError` for any other refusal."""
        with self._lock:
            if self._offline.waiting():
                return None
            try:
                return self._request(method, path, body, idempotent=True, retry=RetryPolicy(retries=0))
            except KBError as error:
                if error.transient:
                    self._offline.failed()
                    return None
                raise

    def create_token(self, name: str, role: str, *, expires_in: int | None = None,
                     reason: str | None = None) -> TokenResult:
        """A new token for `role` (`controller`, `auditor` or `admin`), expiring `expires_in` seconds
        from now (None: never); `reason` is journaled.  Needs an admin token."""
        body = self._request("POST", "/tokens", _http.token_body(name=name, role=role, expires_in=expires_in,
                                                                   reason=reason), idempotent=False)
        return TokenResult.from_json(body)

    def list_tokens(self) -> list[TokenInfo]:
        """Every token (revoked ones too), never a secret; needs an admin token."""
        body = self._request("GET", "/tokens", idempotent=True)
        return [TokenInfo.from_json(t) for t in body["tokens"]]

    def revoke_token(self, name: str, reason: str) -> str:
        """Revokes the token `name` (refused from the next request on) for `reason`; returns when (RFC 3339)."""
        body = self._request("DELETE", f"/tokens/{_http.quote(name)}", {"reason": reason}, idempotent=False)
        return str(body["revoked"])

    def rotate_token(self, name: str, *, expires_in: int | None = None, reason: str | None = None) -> TokenResult:
        """A new secret for the token `name`, same name and role; the old one is refused at once.
        `expires_in` seconds from now, else the expiry stays as it was."""
        body = self._request("POST", f"/tokens/{_http.quote(name)}/rotate",
                                 _http.token_body(expires_in=expires_in, reason=reason), idempotent=False)
        return TokenResult.from_json(body)

    def _request_raw(self, method: str, path: str, *, params: dict[str, Any] | None = None,
                     content: bytes | None = None, content_type: str | None = None,
                     retry: RetryPolicy | None = None) -> httpx.Response:
        """An idempotent request whose body or reply is not JSON; the 2xx response."""
        policy = self.retry if retry is None else retry
        headers = {"Content-Type": content_type} if content_type is not None else None
        attempt = 0
        while True:
            try:
                try:
                    response = self._http.request(method, path, params=params, content=content, headers=headers)
                except httpx.RequestError as exc:
                    raise _http.error_from_exception(exc) from exc
                if not response.is_success:
                    raise _http.error_from_response(response)
                return response
            except KBError as error:
                sent = not isinstance(error.__cause__, _http.NOT_SENT)
                if not policy.should_retry(attempt, error, idempotent=True, sent=sent):
                    raise
            time.sleep(policy.delay(attempt))
            attempt += 1

    # -- evidence and NEEMs -----------------------------------------------------------------

    def put_blob(self, data: bytes, media_type: str = "application/octet-stream") -> str:
        """`POST /blobs`: stores evidence bytes; returns their SHA-256 hex (retried: storing is idempotent)."""
        return self._upload(Blob(data, media_type), retry=None)

    def _upload(self, blob: Blob, retry: RetryPolicy | None) -> str:
        response = self._request_raw("POST", "/blobs", content=blob.data, content_type=blob.media_type, retry=retry)
        return _http.stored_blob(response, blob)

    def get_blob(self, sha256: str) -> bytes:
        """`GET /blobs/{sha256}`: the evidence bytes (checked against their name)."""
        return _http.blob_content(self._request_raw("GET", f"/blobs/{sha256}"), sha256)

    def record_blob(self, blob: Blob) -> str:
        """Spool a blob durably and deliver the spool and outbox; returns `"sha256:<hex>"`.

        Never raises `KBError` (see `client.blobs`): the blob is uploaded before any queued tell."""
        with self._lock:
            self.blobs.add(blob)
            if not self._offline.waiting():
                try:
                    self._deliver(budget=self.timeout)
                except KBError:
                    pass
        return blob.reference

    def neems(self, as_of: float | str | dt.datetime | None = None) -> list[dict[str, Any]]:
        """`GET /neems`: every episode with its time, status and counts."""
        return self._request_raw("GET", "/neems", params=_http.as_of_params(as_of)).json()["neems"]

    def neem(self, id: str, as_of: float | str | dt.datetime | None = None) -> dict[str, Any]:
        """`GET /neems/{id}`: the episode's action tree (`id`: the local name of its IRI)."""
        return self._request_raw("GET", f"/neems/{id}", params=_http.as_of_params(as_of)).json()

    def export(self, id: str, format: str, as_of: float | str | dt.datetime | None = None) -> bytes:
        """`GET /neems/{id}/export`: the episode as turtle, jsonld, owl, prov-json or knowrob (a tar)."""
        return self._request_raw("GET", f"/neems/{id}/export",
                                 params={"format": format, **_http.as_of_params(as_of)}).content

    def import_neem(self, content: bytes) -> dict[str, Any]:
        """`POST /neems/import`: tells a KnowRob export; `{"id", "iri", "facts", "tx", "audit"}`."""
        response = self._request_raw("POST", "/neems/import", content=content, content_type="application/x-tar",
                                     retry=RetryPolicy(retries=0))
        return response.json()

    def sign(self, id: str, meaning: str, *, signer: str, password: str,
             digest: str | None = None) -> dict[str, Any]:
        """`POST /neems/{id}/sign` (auditor or admin token): a `reviewed` or `approved` signature by
        the person `signer`, who re-authenticates with `password` (sent in the body, bound to this
        episode; never logged, never retried).  `digest` (from `signatures(id)["record"]`) binds it to
        the record as reviewed.  The same signature again returns the first, `"existing": True`."""
        body = {"meaning": meaning, "episode": id, "signer": signer, "password": password}
        if digest is not None:
            body["digest"] = digest
        return self._request("POST", f"/neems/{id}/sign", body, idempotent=False, retry=RetryPolicy(retries=0))

    def validate_model(self, digest: str, report: dict[str, Any], *, signer: str, password: str,
                       reason: str | None = None) -> dict[str, Any]:
        """`POST /models/{digest}/validation` (auditor or admin token): marks the learned model
        `digest` validated by `report` (what `tracekb tactile validate` writes), signed by the person
        `signer`, who re-authenticates with `password` (never logged, never retried)."""
        body = {"signer": signer, "password": password, "report": report, "reason": reason}
        return self._request("POST", f"/models/{digest}/validation", body, idempotent=False,
                                  retry=RetryPolicy(retries=0))

    def signatures(self, id: str) -> dict[str, Any]:
        """`GET /neems/{id}/signatures`: `{"episode", "record": {"entries", "digest"}, "signatures": [...]}`,
        each signature's manifestation (printed name, signer, meaning, `signed` time, `text`, ...)."""
        return self._request("GET", f"/neems/{id}/signatures", idempotent=True)

    # -- signers (admin; the password change is the signer's own) ---------------------------

    def create_signer(self, signer: str, printed_name: str, password: str, *,
                      reason: str | None = None) -> SignerInfo:
        """`POST /signers`: a signing credential for a named person; needs an admin token."""
        body = _http.token_body(signer=signer, printed_name=printed_name, password=password, reason=reason)
        return SignerInfo.from_json(self._request("POST", "/signers", body, idempotent=False))

    def list_signers(self) -> list[SignerInfo]:
        """`GET /signers`: every signer, disabled ones too; needs an admin token."""
        return [SignerInfo.from_json(s) for s in (self._request("GET", "/signers", idempotent=True))["signers"]]

    def disable_signer(self, signer: str, reason: str) -> SignerInfo:
        """`DELETE /signers/{signer}`: disabled for good (its id stays taken); needs an admin token."""
        return SignerInfo.from_json(self._request("DELETE", f"/signers/{_http.quote(signer)}", {"reason": reason},
                                                       idempotent=False))

    def unlock_signer(self, signer: str, reason: str) -> SignerInfo:
        """`POST /signers/{signer}/unlock` after a lockout; needs an admin token."""
        return SignerInfo.from_json(self._request("POST", f"/signers/{_http.quote(signer)}/unlock",
                                                       {"reason": reason}, idempotent=False))

    def change_signer_password(self, signer: str, password: str, new_password: str) -> SignerInfo:
        """`POST /signers/{signer}/password`: the signer replaces their password (auditor or admin token)."""
        return SignerInfo.from_json(self._request("POST", f"/signers/{_http.quote(signer)}/password",
                                                       {"password": password, "new_password": new_password},
                                                       idempotent=False, retry=RetryPolicy(retries=0)))

    def report(self, id: str, explain: _http.Explain = True) -> str:
        """`GET /neems/{id}/report`: the audit report, one HTML page; `explain="all"` shows every atom
        the feasibility rules miss, not only the decisive ones."""
        return self._request_raw("GET", f"/neems/{id}/report{_http.report_query(explain)}").text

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
        for blob in self.blobs.pending():  # evidence before the tells that reference it
            try:
                self._upload(blob, retry=no_retry)
            except KBError as error:
                if error.transient:
                    self._offline.failed()
                    raise
                log.warning("the KB refused spooled blob %s (%s); kept in %s", blob.sha256, error,
                            self.blobs.root / "rejected")
                self.blobs.reject(blob)
                continue
            self.blobs.remove(blob)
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

    def episode(self, name: str, *, batch: str | None = None, lot: str | None = None, sample: str | None = None,
                operator: str | None = None) -> Episode:
        """A traced episode; use as `with client.episode("sterility-test-42") as ep:`. The context
        given is recorded with the run's own world state (`ep.state`)."""
        return Episode(self, name, dict(batch=batch, lot=lot, sample=sample, operator=operator))

    def close(self) -> None:
        """Close the HTTP connections and the outbox file (queued tells stay in it)."""
        self._http.close()
        self.outbox.close()

    def __enter__(self) -> KBClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
