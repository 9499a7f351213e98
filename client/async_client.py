"""`AsyncKBClient`: the asyncio twin of `KBClient`, same methods and semantics, awaited."""

from __future__ import annotations

import asyncio
import datetime as dt
import time
from collections.abc import Mapping
from typing import Any

import httpx

from . import _http
from .blobs import Blob, spool_for
from .errors import KBError
from .results import AskResult, SignerInfo, TellResult, TokenInfo, TokenResult
from .retry import OfflineBackoff, RetryPolicy
from .sync_client import OutboxArg, log, make_outbox
from .tracing import AsyncEpisode


class AsyncKBClient:
    """The asyncio client; see `KBClient` for the semantics of every method.

    The outbox is a local SQLite file written synchronously (a few milliseconds at most);
    everything that touches the network is awaited. Deliveries are serialised by an
    `asyncio.Lock`, so concurrent tasks cannot reorder the outbox. Use from one event loop.
    """

    def __init__(self, url: str, token: str | None = None, *, timeout: float = 10.0, retries: int = 2,
                 backoff: float = 0.1, outbox: OutboxArg = None, offline_retry: float = 1.0,
                 transport: httpx.AsyncBaseTransport | None = None) -> None:
        self.url = url
        self.timeout = timeout
        self.retry = RetryPolicy(retries=retries, backoff=backoff)
        self.outbox = make_outbox(outbox, url)
        self.blobs = spool_for(self.outbox.path)
        self._offline = OfflineBackoff(first=offline_retry)
        self._lock = asyncio.Lock()
        self._http = httpx.AsyncClient(base_url=url, headers=_http.headers(token), timeout=timeout,
                                       transport=transport)

    # -- the contract -------------------------------------------------------------------

    async def _request(self, method: str, path: str, body: dict[str, Any] | None = None, *,
                       idempotent: bool, retry: RetryPolicy | None = None) -> dict[str, Any]:
        policy = self.retry if retry is None else retry
        attempt = 0
        while True:
            try:
                try:
                    response = await self._http.request(method, path, json=body)
                except httpx.RequestError as exc:
                    raise _http.error_from_exception(exc) from exc
                return _http.reply(response)
            except KBError as error:
                sent = not isinstance(error.__cause__, _http.NOT_SENT)
                if not policy.should_retry(attempt, error, idempotent=idempotent, sent=sent):
                    raise
            await asyncio.sleep(policy.delay(attempt))
            attempt += 1

    async def tell(self, query: str, reason: str | None = None) -> TellResult:
        """`kb_project(query)`, after delivering the outbox (see `KBClient.tell`)."""
        return await self._change("/tell", query, reason)

    async def untell(self, query: str, reason: str | None = None) -> TellResult:
        """`kb_unproject(query)`, after delivering the outbox."""
        return await self._change("/untell", query, reason)

    async def _change(self, path: str, query: str, reason: str | None) -> TellResult:
        async with self._lock:
            if self.outbox.pending():
                await self._deliver(budget=None)
            body = await self._request("POST", path, _http.tell_body(query, reason), idempotent=False)
        return TellResult.from_json(body)

    async def ask(self, query: str, limit: int = 100, as_of: float | str | dt.datetime | None = None,
                  explain: _http.Explain = False, min_tx: int | None = None, *,
                  bindings: Mapping[str, Any] | None = None) -> AskResult:
        """`kb_call(query)` with `bindings` (see `KBClient.ask`)."""
        body = await self._request("POST", "/ask", _http.ask_body(query, limit, as_of, explain, min_tx, bindings),
                                   idempotent=True)
        return AskResult.from_json(body)

    async def health(self) -> dict[str, Any]:
        """`GET /health`."""
        return await self._request("GET", "/health", idempotent=True)

    async def probe(self, method: str, path: str, body: dict[str, Any] | None = None) -> dict[str, Any] | None:
        """`KBClient.probe`, awaited."""
        async with self._lock:
            if self._offline.waiting():
                return None
            try:
                return await self._request(method, path, body, idempotent=True, retry=RetryPolicy(retries=0))
            except KBError as error:
                if error.transient:
                    self._offline.failed()
                    return None
                raise

    async def create_token(self, name: str, role: str, *, expires_in: int | None = None,
                     reason: str | None = None) -> TokenResult:
        """A new token for `role` (`controller`, `auditor` or `admin`), expiring `expires_in` seconds
        from now (None: never); `reason` is journaled.  Needs an admin token."""
        body = await self._request("POST", "/tokens", _http.token_body(name=name, role=role, expires_in=expires_in,
                                                                   reason=reason), idempotent=False)
        return TokenResult.from_json(body)

    async def list_tokens(self) -> list[TokenInfo]:
        """Every token (revoked ones too), never a secret; needs an admin token."""
        body = await self._request("GET", "/tokens", idempotent=True)
        return [TokenInfo.from_json(t) for t in body["tokens"]]

    async def revoke_token(self, name: str, reason: str) -> str:
        """Revokes the token `name` (refused from the next request on) for `reason`; returns when (RFC 3339)."""
        body = await self._request("DELETE", f"/tokens/{_http.quote(name)}", {"reason": reason}, idempotent=False)
        return str(body["revoked"])

    async def rotate_token(self, name: str, *, expires_in: int | None = None, reason: str | None = None) -> TokenResult:
        """A new secret for the token `name`, same name and role; the old one is refused at once.
        `expires_in` seconds from now, else the expiry stays as it was."""
        body = await self._request("POST", f"/tokens/{_http.quote(name)}/rotate",
                                 _http.token_body(expires_in=expires_in, reason=reason), idempotent=False)
        return TokenResult.from_json(body)

    async def _request_raw(self, method: str, path: str, *, params: dict[str, Any] | None = None,
                           content: bytes | None = None, content_type: str | None = None,
                           retry: RetryPolicy | None = None) -> httpx.Response:
        """An idempotent request whose body or reply is not JSON; the 2xx response."""
        policy = self.retry if retry is None else retry
        headers = {"Content-Type": content_type} if content_type is not None else None
        attempt = 0
        while True:
            try:
                try:
                    response = await self._http.request(method, path, params=params, content=content, headers=headers)
                except httpx.RequestError as exc:
                    raise _http.error_from_exception(exc) from exc
                if not response.is_success:
                    raise _http.error_from_response(response)
                return response
            except KBError as error:
                sent = not isinstance(error.__cause__, _http.NOT_SENT)
                if not policy.should_retry(attempt, error, idempotent=True, sent=sent):
                    raise
            await asyncio.sleep(policy.delay(attempt))
            attempt += 1

    # -- evidence and NEEMs (see `KBClient`) --------------------------------------------------

    async def put_blob(self, data: bytes, media_type: str = "application/octet-stream") -> str:
        """`POST /blobs`; returns the SHA-256 hex."""
        return await self._upload(Blob(data, media_type), retry=None)

    async def _upload(self, blob: Blob, retry: RetryPolicy | None) -> str:
        response = await self._request_raw("POST", "/blobs", content=blob.data, content_type=blob.media_type,
                                           retry=retry)
        return _http.stored_blob(response, blob)

    async def get_blob(self, sha256: str) -> bytes:
        """`GET /blobs/{sha256}`."""
        return _http.blob_content(await self._request_raw("GET", f"/blobs/{sha256}"), sha256)

    async def record_blob(self, blob: Blob) -> str:
        """Spool a blob durably, then deliver spool and outbox; returns `"sha256:<hex>"`; never raises `KBError`."""
        self.blobs.add(blob)
        async with self._lock:
            if not self._offline.waiting():
                try:
                    await self._deliver(budget=self.timeout)
                except KBError:
                    pass
        return blob.reference

    async def neems(self, as_of: float | str | dt.datetime | None = None) -> list[dict[str, Any]]:
        """`GET /neems`."""
        return (await self._request_raw("GET", "/neems", params=_http.as_of_params(as_of))).json()["neems"]

    async def neem(self, id: str, as_of: float | str | dt.datetime | None = None) -> dict[str, Any]:
        """`GET /neems/{id}`."""
        return (await self._request_raw("GET", f"/neems/{id}", params=_http.as_of_params(as_of))).json()

    async def export(self, id: str, format: str, as_of: float | str | dt.datetime | None = None) -> bytes:
        """`GET /neems/{id}/export`."""
        response = await self._request_raw("GET", f"/neems/{id}/export",
                                           params={"format": format, **_http.as_of_params(as_of)})
        return response.content

    async def import_neem(self, content: bytes) -> dict[str, Any]:
        """`POST /neems/import`."""
        response = await self._request_raw("POST", "/neems/import", content=content,
                                           content_type="application/x-tar", retry=RetryPolicy(retries=0))
        return response.json()

    async def sign(self, id: str, meaning: str, *, signer: str, password: str,
             digest: str | None = None) -> dict[str, Any]:
        """`POST /neems/{id}/sign` (auditor or admin token): a `reviewed` or `approved` signature by
        the person `signer`, who re-authenticates with `password` (sent in the body, bound to this
        episode; never logged, never retried).  `digest` (from `signatures(id)["record"]`) binds it to
        the record as reviewed.  The same signature again returns the first, `"existing": True`."""
        body = {"meaning": meaning, "episode": id, "signer": signer, "password": password}
        if digest is not None:
            body["digest"] = digest
        return await self._request("POST", f"/neems/{id}/sign", body, idempotent=False, retry=RetryPolicy(retries=0))

    async def validate_model(self, digest: str, report: dict[str, Any], *, signer: str, password: str,
                             reason: str | None = None) -> dict[str, Any]:
        """`POST /models/{digest}/validation` (auditor or admin token): marks the learned model
        `digest` validated by `report` (what `tracekb tactile validate` writes), signed by the person
        `signer`, who re-authenticates with `password` (never logged, never retried)."""
        body = {"signer": signer, "password": password, "report": report, "reason": reason}
        return await self._request("POST", f"/models/{digest}/validation", body, idempotent=False,
                                   retry=RetryPolicy(retries=0))

    async def signatures(self, id: str) -> dict[str, Any]:
        """`GET /neems/{id}/signatures`: `{"episode", "record": {"entries", "digest"}, "signatures": [...]}`,
        each signature's manifestation (printed name, signer, meaning, `signed` time, `text`, ...)."""
        return await self._request("GET", f"/neems/{id}/signatures", idempotent=True)

    # -- signers (admin; the password change is the signer's own) ---------------------------

    async def create_signer(self, signer: str, printed_name: str, password: str, *,
                      reason: str | None = None) -> SignerInfo:
        """`POST /signers`: a signing credential for a named person; needs an admin token."""
        body = _http.token_body(signer=signer, printed_name=printed_name, password=password, reason=reason)
        return SignerInfo.from_json(await self._request("POST", "/signers", body, idempotent=False))

    async def list_signers(self) -> list[SignerInfo]:
        """`GET /signers`: every signer, disabled ones too; needs an admin token."""
        return [SignerInfo.from_json(s) for s in (await self._request("GET", "/signers", idempotent=True))["signers"]]

    async def disable_signer(self, signer: str, reason: str) -> SignerInfo:
        """`DELETE /signers/{signer}`: disabled for good (its id stays taken); needs an admin token."""
        return SignerInfo.from_json(await self._request("DELETE", f"/signers/{_http.quote(signer)}", {"reason": reason},
                                                       idempotent=False))

    async def unlock_signer(self, signer: str, reason: str) -> SignerInfo:
        """`POST /signers/{signer}/unlock` after a lockout; needs an admin token."""
        return SignerInfo.from_json(await self._request("POST", f"/signers/{_http.quote(signer)}/unlock",
                                                       {"reason": reason}, idempotent=False))

    async def change_signer_password(self, signer: str, password: str, new_password: str) -> SignerInfo:
        """`POST /signers/{signer}/password`: the signer replaces their password (auditor or admin token)."""
        return SignerInfo.from_json(await self._request("POST", f"/signers/{_http.quote(signer)}/password",
                                                       {"password": password, "new_password": new_password},
                                                       idempotent=False, retry=RetryPolicy(retries=0)))

    async def report(self, id: str, explain: _http.Explain = True) -> str:
        """`GET /neems/{id}/report` (see `KBClient.report`)."""
        return (await self._request_raw("GET", f"/neems/{id}/report{_http.report_query(explain)}")).text

    # -- the outbox -----------------------------------------------------------------------

    def queue(self, query: str, reason: str | None = None, *, kind: str = "tell") -> int:
        """Store a tell in the outbox without delivering it (synchronous: usable from plain functions)."""
        return self.outbox.append(kind, query, reason)

    async def record(self, query: str, reason: str | None = None, *, kind: str = "tell") -> bool:
        """Queue a self-contained tell and deliver the outbox in order; never raises `KBError` (see `KBClient.record`)."""
        self.queue(query, reason, kind=kind)
        async with self._lock:
            if self._offline.waiting():
                return False
            try:
                await self._deliver(budget=self.timeout)
            except KBError:
                return False
            return self.outbox.pending() == 0

    async def flush(self) -> int:
        """Deliver every queued tell in order; raises `KBError` if the KB is unreachable (see `KBClient.flush`)."""
        async with self._lock:
            return await self._deliver(budget=None)

    def pending(self) -> int:
        """Number of queued, undelivered tells."""
        return self.outbox.pending()

    async def _deliver(self, budget: float | None) -> int:
        deadline = None if budget is None else time.monotonic() + budget
        delivered = 0
        no_retry = RetryPolicy(retries=0)
        for blob in self.blobs.pending():  # evidence before the tells that reference it
            try:
                await self._upload(blob, retry=no_retry)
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
                    await self._request("POST", "/" + entry.kind, _http.tell_body(entry.query, entry.reason),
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
                operator: str | None = None) -> AsyncEpisode:
        """A traced episode; use as `async with client.episode("sterility-test-42") as ep:`. The context
        given is recorded with the run's own world state (`ep.state`)."""
        return AsyncEpisode(self, name, dict(batch=batch, lot=lot, sample=sample, operator=operator))

    async def aclose(self) -> None:
        """Close the HTTP connections and the outbox file (queued tells stay in it)."""
        await self._http.aclose()
        self.outbox.close()

    async def __aenter__(self) -> AsyncKBClient:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.aclose()
