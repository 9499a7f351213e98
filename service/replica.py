"""`tracekb serve --replica-of URL`: a read-only service that follows its primary's journal.

The knowledge base is opened read-only on the primary's PostgreSQL database (or on a hot
standby of it).  `Replica` keeps it up to date on a thread of its own with
`KnowledgeBase.catch_up` (checked, see `tracekb.kb.engine.follower`): at once when the primary
NOTIFYs `tracekb_tx` (its commits do, and PostgreSQL delivers that only when a commit succeeds),
and every `interval` seconds in any case, since a hot standby delivers no notifications (there
polling is the only path) and a lost connection loses them.  Both paths run the same catch-up.

It answers asks, reports its lag (`/health`, `/metrics`) and refuses every change (`ReadOnly`):
a tell, untell, signature or token change needs the primary's writer lock and signing key.
An ask may wait for the transaction its caller wrote (`wait_for`, the ask's `min_tx`).  A
journal that does not verify stops following for good; `/health` then says which entry.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import os
import threading
import time
from pathlib import Path

import psycopg
from fastapi.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.errors import IntegrityError
from tracekb.kb.trail.postgres import CHANNEL
from tracekb.kb.trail.store import redact

from .auth import Refused, TokenStore

log = logging.getLogger("tracekb.service")

#: Seconds between attempts to LISTEN again where notifications failed (a hot standby refuses).
RELISTEN = 60.0
#: What a replica serves to everyone: every other request changes something.
READ_METHODS = ("GET", "HEAD", "OPTIONS")


class Replica:
    """Follows the journal of the read-only `kb` in the PostgreSQL database `url` (see the module
    docstring); `primary`, the primary service's URL, is named in refusals when given."""

    def __init__(self, kb: KnowledgeBase, url: str, interval: float = 1.0, primary: str | None = None) -> None:
        if not kb.read_only:
            raise ValueError("a replica's knowledge base is read-only")
        if not interval > 0:
            raise ValueError("the follow interval must be positive")
        self.kb = kb
        self.url = url
        self.name = redact(url)
        self.interval = interval
        self.primary = primary
        #: whether notifications from the primary wake it (else it polls only)
        self.listening = False
        #: why the journal could not be read at the last attempt, None when it could
        self.problem: str | None = None
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._waiters: list[tuple[int, asyncio.Future[None]]] = []
        self._tokens: TokenStore | None = None

    # -- refusals --------------------------------------------------------------

    def refusal(self) -> str:
        """The message of a refused change: it names the primary, never with a password."""
        where = f"the primary service at {redact(self.primary)}" if self.primary else "the primary service"
        return (f"this service is a read-only replica of the journal in {self.name}; send tells, untells, "
                f"signatures and token changes to {where}")

    # -- following -------------------------------------------------------------

    def start(self, loop: asyncio.AbstractEventLoop, tokens: TokenStore | None = None) -> None:
        """Starts following; waiters of `wait_for` are woken on `loop`.  `tokens` is read again
        whenever its file changed, checked at each catch-up (`TokenStore.reload`)."""
        self._loop = loop
        self._tokens = tokens
        self._thread = threading.Thread(target=self._follow, name="tracekb-replica", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(30.0)  # a catch-up in progress finishes its batch

    async def wait_for(self, tx: int, timeout: float) -> bool:
        """Whether the store has applied transaction `tx` within `timeout` seconds (at once
        when it has); False also when following stopped before it."""
        if self.kb.tx >= tx:
            return True
        if self.kb.follow_failure is not None:
            return False
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._waiters.append((tx, future))
        if self.kb.tx >= tx:  # applied after the check above, before the follow thread saw a waiter
            self._waiters.remove((tx, future))
            return True
        try:
            await asyncio.wait_for(asyncio.shield(future), timeout)
        except asyncio.TimeoutError:
            pass
        finally:
            self._waiters = [w for w in self._waiters if w[1] is not future]
        return self.kb.tx >= tx

    def _woken(self) -> None:
        """On the loop: settles the waiters whose transaction is applied (all, once following stopped)."""
        position, stopped = self.kb.tx, self.kb.follow_failure is not None
        for tx, future in self._waiters:
            if (tx <= position or stopped) and not future.done():
                future.set_result(None)

    def _follow(self) -> None:
        """The follow thread: catch up, then wait for a notification or the interval, until stopped."""
        listener: psycopg.Connection | None = None
        next_listen = 0.0
        try:
            while not self._stopping.is_set():
                if listener is None and time.monotonic() >= next_listen:
                    listener = self._listen()
                    if listener is None:
                        next_listen = time.monotonic() + RELISTEN
                if not self._catch_up():
                    return
                if listener is None:
                    self._stopping.wait(self.interval)
                    continue
                try:
                    self._notified(listener)
                except psycopg.Error as exc:
                    log.warning("replica: notifications from %s stopped (%s); polling every %g s",
                                self.name, _one_line(exc), self.interval)
                    listener.close()
                    listener, self.listening = None, False
        finally:
            if listener is not None:
                listener.close()

    def _notified(self, listener: psycopg.Connection) -> None:
        """Returns at the primary's next notification, after `interval` seconds, or once stopping
        (within a second, so that a long interval does not hold up a shutdown)."""
        deadline = time.monotonic() + self.interval
        while not self._stopping.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                return
            for _ in listener.notifies(timeout=min(left, 1.0), stop_after=1):
                return  # the payload (the last seq) only wakes it; catch_up reads the journal

    def _catch_up(self) -> bool:
        """One catch-up (and a look at the token file); False once the journal did not verify
        (following stops)."""
        if self._tokens is not None:
            self._tokens.reload()
        try:
            self.kb.catch_up()
            if self.problem is not None:
                log.info("replica: %s can be read again", self.name)
            self.problem = None
        except IntegrityError as exc:
            log.error("replica: the journal in %s does not verify: %s; following stopped", self.name, exc.message)
            self._wake()
            return False
        except QueryError as exc:
            if self.problem is None:
                log.error("replica: %s; trying again every %g s", exc.message, self.interval)
            self.problem = exc.message
        except Exception as exc:  # not expected; the thread must not end while /health says ok
            log.exception("replica: catching up failed; trying again every %g s", self.interval)
            self.problem = f"catching up failed: {exc}"
        self._wake()
        return True

    def _wake(self) -> None:
        if self._loop is not None and self._waiters:
            try:
                self._loop.call_soon_threadsafe(self._woken)
            except RuntimeError:
                pass  # the loop is closed: the service is stopping

    def _listen(self) -> psycopg.Connection | None:
        """A connection LISTENing to the primary's commits, or None where that fails (a hot standby)."""
        try:
            conn = psycopg.connect(self.url, autocommit=True, application_name="tracekb-replica", connect_timeout=5)
        except psycopg.Error as exc:
            log.warning("replica: cannot connect to %s to listen (%s); polling every %g s",
                        self.name, _one_line(exc), self.interval)
            return None
        try:
            conn.execute(f"LISTEN {CHANNEL}")
        except psycopg.Error as exc:
            conn.close()
            log.info("replica: %s delivers no notifications (%s); polling every %g s",
                     self.name, _one_line(exc), self.interval)
            return None
        self.listening = True
        return conn


def default_cache(url: str, data_dir: Path) -> Path:
    """A replica's snapshot cache when `--cache` is not given: a per-user directory
    (`$XDG_CACHE_HOME`, else `~/.cache`) keyed by the journal's redacted URL and the replica's
    data directory, so two replicas on one host never share one."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    key = hashlib.sha256(f"{redact(url)}\n{data_dir.resolve()}".encode()).hexdigest()[:16]
    return base / "tracekb" / f"replica-{key}"


def _one_line(exc: Exception) -> str:
    return str(exc).strip().replace("\n", " ") or type(exc).__name__


class ReadOnly:
    """ASGI middleware of a replica: a request that would change something (any method but GET,
    HEAD and OPTIONS) from an authenticated caller gets 403 `permission_error` naming the
    primary; an unauthenticated one goes on, to its 401."""

    def __init__(self, app: ASGIApp, tokens: TokenStore, message: str) -> None:
        self.app = app
        self.tokens = tokens
        self.message = message

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] not in READ_METHODS and self._authenticated(scope):
            response = JSONResponse({"error": {"type": "permission_error", "message": self.message}}, status_code=403)
            await response(scope, receive, send)
            return
        await self.app(scope, receive, send)

    def _authenticated(self, scope: Scope) -> bool:
        header = dict(scope["headers"]).get(b"authorization", b"").decode("latin-1")
        scheme, _, token = header.partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            return False
        try:
            return self.tokens.authenticate(token.strip()) is not None
        except Refused:
            return False
