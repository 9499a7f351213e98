"""The worker side of `tracekb serve --workers N`: one writer, the others read replicas.

Worker 0 is the writer: it holds the data directory's writer lock, group-commits every
write, and serves, beside the public port, a private unix socket (mode 0600, in the
parent's private 0700 directory) on which the readers hand it the requests they do not
answer themselves.  Every other worker is a reader: a read-only engine that follows the
writer's journal (`KnowledgeBase.catch_up`).  The pieces, all plain ASGI:

- `Position`, the journal position the writer has published, in a shared 8-byte file:
  the writer stores its `tx` before the first byte of every reply (`PublishPosition`), so
  whatever a reply acknowledged is at or below it.  A reader, before an ask, catches up to
  the position it reads when the ask arrives (`Reader.caught_up`): an acknowledged tell is
  visible to every later ask on every worker.
- `Forward`, on a reader: `POST /ask` and `GET /metrics` are answered here; every other
  request (tells, untells, tokens, signatures, episodes, `GET /health`...) goes to the
  writer unchanged and its reply comes back unchanged (status, headers, body).  A writer
  that is not running is 503 `system_error` (nothing changed); one that stopped while it
  handled the request is 502 `system_error` (whether it took effect is unknown).
- `Private`, on the writer: the requests readers relay on the private socket keep the client
  address they name (for the journal); the readers' own calls there, `/_workers/record` and
  `/_workers/usage`, journal a reader's fact-less events (a failed authentication) and hand
  over when tokens were last used on it.  A relayed request never reaches those two.
- `Reader`, what a reader's app (`service.app.create_app`) does differently: it catches up
  before an ask, journals through the writer, and sends token usage to it.
"""

from __future__ import annotations

import asyncio
import ctypes
import logging
import mmap
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import orjson
from starlette.requests import ClientDisconnect
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.errors import IntegrityError

from .limits import BodySizeLimit

log = logging.getLogger("tracekb.service")

WRITER_SOCKET = "writer.sock"
POSITION_FILE = "position"
#: The header naming the worker whose connection a reply came from (`tracekb serve --workers`).
WORKER_HEADER = b"tracekb-worker"
#: The client address a reader hands the writer with a request (trusted on the private socket only).
CLIENT_HEADER = b"tracekb-client"
#: Request headers a relay does not pass on: those of one hop only (RFC 9110 section 7.6.1), those
#: httpx writes itself (`host`, `content-length`), and a client's own `tracekb-client`.
_HOP = frozenset({b"connection", b"keep-alive", b"proxy-connection", b"transfer-encoding", b"upgrade", b"te",
                  b"trailer", b"host", b"content-length", b"expect", CLIENT_HEADER})
#: Reply headers not passed back: one hop's, and those the reader's own server writes.
_REPLY_HOP = frozenset({b"connection", b"keep-alive", b"transfer-encoding", b"date", b"server", WORKER_HEADER})


class Position:
    """The writer's published journal position: a 64-bit counter in `path`, shared by mmap.

    One aligned 8-byte store (ctypes) is atomic on the machines we run on; only the writer
    stores, and never a smaller value than it stored before."""

    def __init__(self, path: Path) -> None:
        fd = os.open(path, os.O_RDWR | os.O_CLOEXEC)
        try:
            self._map = mmap.mmap(fd, 8)
        finally:
            os.close(fd)
        self._value = ctypes.c_int64.from_buffer(self._map)

    @staticmethod
    def create(path: Path) -> None:
        """A new counter at 0 (the parent's, before any worker starts)."""
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o600)
        try:
            os.write(fd, bytes(8))
        finally:
            os.close(fd)

    def read(self) -> int:
        return self._value.value

    def publish(self, seq: int) -> None:
        if seq > self._value.value:
            self._value.value = seq


def error_reply(status: int, type: str, message: str, headers: list[tuple[bytes, bytes]] = ()) -> list[Message]:
    """The ASGI messages of a JSON error reply, as `service.app.error_response` writes it."""
    return _json_reply(status, {"error": {"type": type, "message": message}}, headers)


class WorkerHeader:
    """ASGI middleware: `tracekb-worker: INDEX` on every reply, so that a client (and a test)
    sees which worker its connection reached."""

    def __init__(self, app: ASGIApp, index: int) -> None:
        self.app = app
        self.header = (WORKER_HEADER, str(index).encode())

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def marked(message: Message) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", ()), self.header]}
            await send(message)

        await self.app(scope, receive, marked)


class PublishPosition:
    """ASGI middleware of the writer: publishes `kb.tx` before each reply starts, so that the
    position readers catch up to covers every write a reply acknowledged."""

    def __init__(self, app: ASGIApp, kb: KnowledgeBase, position: Position) -> None:
        self.app = app
        self.kb = kb
        self.position = position

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def publishing(message: Message) -> None:
            if message["type"] == "http.response.start":
                self.position.publish(self.kb.tx)
            await send(message)

        await self.app(scope, receive, publishing)


class Private:
    """The writer's dispatcher: requests on the private socket `path` are the readers'.

    A request a reader relays names its client (`CLIENT_HEADER`, always set by `Forward`) and
    goes to `app` with that address.  The reader's own calls name none: `/_workers/record`
    journals its fact-less event, `/_workers/usage` takes its token uses.  Requests on the
    public port go to `app` as they are (`/_workers/...` is a 404 there, as it is relayed)."""

    def __init__(self, app: ASGIApp, path: Path, record: Callable[..., Any],
                 note_usage: Callable[[dict[str, float]], None]) -> None:
        self.app = app
        self.path = str(path)
        self.record = record
        self.note_usage = note_usage

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        server = scope.get("server")
        if scope["type"] != "http" or not server or server[0] != self.path:
            await self.app(scope, receive, send)
            return
        named = next((v for k, v in scope.get("headers", ()) if k == CLIENT_HEADER), None)
        if named is not None:  # a request a reader relays: never one of the routes below
            await self.app({**scope, "client": (named.decode("latin-1"), 0)}, receive, send)
            return
        if scope["path"] == "/_workers/record" and scope["method"] == "POST":
            messages = await self._record(orjson.loads(await _body(receive)))
        elif scope["path"] == "/_workers/usage" and scope["method"] == "POST":
            self.note_usage({str(k): float(v) for k, v in orjson.loads(await _body(receive)).items()})
            messages = _json_reply(200, {"ok": True})
        else:
            await self.app(scope, receive, send)
            return
        for message in messages:
            await send(message)

    async def _record(self, event: dict[str, Any]) -> list[Message]:
        try:
            tx = await asyncio.to_thread(self.record, event["op"], event["actor"], event["detail"],
                                         reason=event.get("reason"), role=event["role"])
        except QueryError as exc:
            return error_reply(503, exc.type, exc.message)
        return _json_reply(200, {"tx": tx})


def _json_reply(status: int, value: Any, headers: list[tuple[bytes, bytes]] = ()) -> list[Message]:
    body = orjson.dumps(value)
    return [{"type": "http.response.start", "status": status,
             "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                         *headers]},
            {"type": "http.response.body", "body": body}]


async def _body(receive: Receive) -> bytes:
    """A request's whole body; `ClientDisconnect` when the client left before it was sent."""
    chunks = []
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            raise ClientDisconnect
        chunks.append(message.get("body", b""))
        if not message.get("more_body", False):
            return b"".join(chunks)


def writer_client(channel: Path) -> httpx.AsyncClient:
    """A client of the writer's private socket in `channel`.  No read timeout: the writer
    bounds every query by its time limit, and a tell waits for its group commit."""
    logging.getLogger("httpx").setLevel(logging.WARNING)  # not a log line per relayed request
    return httpx.AsyncClient(transport=httpx.AsyncHTTPTransport(uds=str(channel / WRITER_SOCKET)),
                             base_url="http://writer", timeout=httpx.Timeout(None, connect=10.0))


class WriterGone(Exception):
    """The writer could not be reached (`sent` False) or stopped during the request (True)."""

    def __init__(self, sent: bool, detail: str) -> None:
        super().__init__(detail)
        self.sent = sent


def not_running(sent: bool) -> tuple[int, str]:
    """The status and message of a request the writer could not answer."""
    if not sent:
        return 503, ("the writer (worker 0) is not running; it is being restarted, and nothing was changed: "
                     "try again")
    return 502, ("the writer (worker 0) stopped while it handled this request; whether it took effect is "
                 "unknown: ask before repeating it")


class Forward:
    """A reader's ASGI app: `local` (method, path) pairs are served by `app`, every other
    request is handed to the writer and its reply relayed unchanged.  A body over
    `max_body_bytes` is refused here (413) as the writer would, before it is read whole."""

    def __init__(self, app: ASGIApp, client: httpx.AsyncClient, local: frozenset[tuple[str, str]],
                 max_body_bytes: int) -> None:
        self.app = app
        self.client = client
        self.local = local
        self.relay = BodySizeLimit(self._relay, max_bytes=max_body_bytes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or (scope["method"], scope["path"]) in self.local:
            await self.app(scope, receive, send)
        else:
            await self.relay(scope, receive, send)

    async def _relay(self, scope: Scope, receive: Receive, send: Send) -> None:
        try:
            body = await _body(receive)
        except ClientDisconnect:
            return
        headers = [(k, v) for k, v in scope["headers"] if k not in _HOP]
        client = scope.get("client")
        headers.append((CLIENT_HEADER, client[0].encode("latin-1") if client else b"unknown"))
        request = self.client.build_request(scope["method"], scope["raw_path"].decode("latin-1"),
                                            params=scope["query_string"].decode("latin-1") or None,
                                            headers=headers, content=body)
        started = False
        try:
            try:
                reply = await self.client.send(request, stream=True)
            except (httpx.ConnectError, httpx.ConnectTimeout, httpx.PoolTimeout) as exc:
                raise WriterGone(False, str(exc)) from None
            try:
                await send({"type": "http.response.start", "status": reply.status_code,
                            "headers": [(k, v) for k, v in reply.headers.raw if k.lower() not in _REPLY_HOP]})
                started = True
                async for chunk in reply.aiter_raw():
                    await send({"type": "http.response.body", "body": chunk, "more_body": True})
                await send({"type": "http.response.body", "body": b""})
            finally:
                await reply.aclose()
        except httpx.TransportError as exc:
            if started:
                raise  # the reply was cut short: the connection is closed as the writer's was
            await self._gone(send, WriterGone(True, str(exc)))
        except WriterGone as exc:
            await self._gone(send, exc)

    @staticmethod
    async def _gone(send: Send, exc: WriterGone) -> None:
        status, message = not_running(exc.sent)
        log.warning("%s (%s)", message, exc)
        for part in error_reply(status, "system_error", message, [(b"retry-after", b"1")]):
            await send(part)


class Reader:
    """What a reader's app does differently from the writer's (`create_app(reader=...)`)."""

    def __init__(self, kb: KnowledgeBase, position: Position, client: httpx.AsyncClient) -> None:
        self._kb = kb
        self._position = position
        self._client = client
        self._catching_up: asyncio.Future[int] | None = None

    async def caught_up(self) -> None:
        """Returns once this worker's engine has applied the journal up to the position the
        writer published when it was called; `system_error` when it cannot."""
        target = self._position.read()
        for _ in range(2):  # a catch-up already running may have read the journal before `target`
            if self._kb.tx >= target:
                return
            try:
                await asyncio.shield(self._catch_up())
            except IntegrityError as exc:  # following stopped for good: not the asker's fault, a 503
                raise QueryError("system_error", f"this worker stopped following the journal: {exc.message}") from None
        if self._kb.tx < target:
            raise QueryError("system_error", f"this worker's engine is at journal entry {self._kb.tx}, "
                                             f"behind the {target} the writer committed")

    def _catch_up(self) -> asyncio.Future[int]:
        """The catch-up running on a thread of its own, or a new one: one at a time."""
        if self._catching_up is None or self._catching_up.done():
            self._catching_up = asyncio.get_running_loop().run_in_executor(None, self._kb.catch_up)
        return self._catching_up

    async def follow(self, every: float = 0.02) -> None:
        """Catches up in the background whenever the writer publishes a newer position, so
        that an ask rarely waits for it (a task for the life of the app)."""
        reported = None
        while True:
            await asyncio.sleep(every)
            if self._kb.tx < self._position.read():
                try:
                    await self.caught_up()
                except Exception as exc:  # the next ask reports it; the next turn tries again
                    if str(exc) != reported:  # once, not 50 times a second
                        log.error("cannot follow the journal: %s", exc)
                    reported = str(exc)

    async def record(self, op: str, actor: str, detail: str, reason: str | None, role: str) -> int:
        """Journals a fact-less event through the writer; its transaction number."""
        try:
            reply = await self._client.post("/_workers/record", json={"op": op, "actor": actor, "detail": detail,
                                                                      "reason": reason, "role": role})
        except httpx.TransportError as exc:
            raise QueryError("system_error", not_running(not isinstance(exc, httpx.ConnectError))[1]) from None
        body = reply.json()
        if reply.status_code != 200:
            raise QueryError(body["error"]["type"], body["error"]["message"])
        return int(body["tx"])

    async def send_usage(self, used: dict[str, float]) -> None:
        """Hands the writer when tokens were last used on this worker."""
        if used:
            (await self._client.post("/_workers/usage", json=used)).raise_for_status()
