"""`tracekb serve`: open the store, set up the tokens, run uvicorn."""

from __future__ import annotations

import gc
import importlib.util
import logging
import os
import signal
import socket
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.trail.store import redact

from . import worker_roles
from .app import create_app
from .auth import ENV_ADMIN_NAME, TokenStore, write_private
from .busy_poll import DEFAULT_WINDOW_US, BusyPolling
from .replica import Replica, default_cache
from .signers import SignerStore

if TYPE_CHECKING:
    import uvicorn
    from starlette.types import ASGIApp


def bundled(package: str, pattern: str) -> tuple[Path, ...]:
    """The files matching `pattern` of a data package installed with tracekb (`tracekb.ontology`
    is ontology/, `tracekb.rules` is rules/), editable or from a wheel."""
    spec = importlib.util.find_spec(package)
    folders = [Path(p) for p in (spec.submodule_search_locations or [])] if spec else []
    return tuple(sorted({file for folder in folders if folder.is_dir() for file in folder.glob(pattern)}))


# The project's own TraceBot process ontology and rule base, which --ontology and --rules add to.
BUNDLED_ONTOLOGIES = bundled("tracekb.ontology", "*.ttl")
BUNDLED_RULES = bundled("tracekb.rules", "*.swrl")
ADMIN_TOKEN_FILE = "admin.token"


def admin_tokens(data_dir: Path | None) -> tuple[TokenStore, str, str | None]:
    """The token store, a line saying where the admin token comes from, and the name of the
    admin token made now (None when none was).

    TRACEKB_ADMIN_TOKEN, when set, is an admin token for this process.  Without
    it, and with no admin token stored yet, a new one is written to
    `admin.token` (mode 0600) in the data directory, or in a private temporary
    directory with --memory.  When that file was removed, the new token gets
    a name no token has (`admin-2`, ...): the old one stays valid, and the
    journal tells the two apart.  The service never runs without a token.
    """
    store = TokenStore(data_dir / "tokens.json" if data_dir is not None else None)
    secret = os.environ.get("TRACEKB_ADMIN_TOKEN")
    if secret:
        store.add_secret(ENV_ADMIN_NAME, "admin", secret, persist=False)
        return store, "admin token: TRACEKB_ADMIN_TOKEN", None
    folder = data_dir if data_dir is not None else Path(tempfile.mkdtemp(prefix="tracekb-"))
    token_file = folder / ADMIN_TOKEN_FILE
    if len(store) > 0 and token_file.is_file():
        return store, f"admin token: in {token_file}", None
    name = store.free_name("admin")
    write_private(token_file, store.create(name, "admin")[0] + "\n")
    return store, f"admin token {name!r}: in {token_file}", name


@dataclass(frozen=True)
class Worker:
    """This process's part in `tracekb serve --workers N` (`service.workers`): worker 0 is the
    writer, the others are readers; `channel` is the parent's private directory (the
    writer's socket, the published position)."""

    index: int
    channel: Path

    @property
    def writer(self) -> bool:
        return self.index == 0


#: What a reader answers itself; it hands every other request to the writer (`worker_roles.Forward`).
READER_LOCAL = frozenset({("POST", "/ask"), ("GET", "/metrics")})


def public_socket(host: str, port: int) -> socket.socket:
    """A listening socket on host:port shared with the other workers (SO_REUSEPORT: the kernel
    spreads new connections over the workers listening)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    sock.bind((host, port))
    sock.listen(2048)
    sock.set_inheritable(False)
    return sock


def private_socket(path: Path) -> socket.socket:
    """The writer's unix socket at `path`, mode 0600 from the start."""
    path.unlink(missing_ok=True)  # the socket of a writer that died
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    umask = os.umask(0o177)
    try:
        sock.bind(str(path))
    finally:
        os.umask(umask)
    sock.listen(2048)
    return sock


def replica_tokens(data_dir: Path) -> tuple[TokenStore, str]:
    """A replica's tokens: those of `<data>/tokens.json` (a copy of the primary's) and
    TRACEKB_ADMIN_TOKEN.  It makes none (a token made is journaled, and a replica journals
    nothing): without any, `QueryError`."""
    store = TokenStore(data_dir / "tokens.json")
    secret = os.environ.get("TRACEKB_ADMIN_TOKEN")
    if secret:
        store.add_secret(ENV_ADMIN_NAME, "admin", secret, persist=False)
    if len(store) == 0:
        raise QueryError("existence_error", f"a replica makes no token: copy the primary's tokens.json into "
                                            f"{data_dir}, or set TRACEKB_ADMIN_TOKEN")
    return store, f"{len(store)} tokens" + (", TRACEKB_ADMIN_TOKEN among them" if secret else "")


def serve(
    data: str | None,
    host: str,
    port: int,
    ontologies: list[str],
    rules: list[str],
    max_body_bytes: int = 1 << 20,
    time_limit: float = 5.0,
    *,
    gmp: bool = False,
    witness: str | None = None,
    checkpoint_every: int = 1000,
    checkpoint_interval: float = 60.0,
    max_answer_bytes: int = 64 << 20,
    store: str | None = None,
    archive_after: float | None = None,
    worker: Worker | None = None,
    replica_of: str | None = None,
    follow_interval: float = 1.0,
    primary: str | None = None,
    cache: str | None = None,
    busy_poll: float = DEFAULT_WINDOW_US / 1e6,
) -> int:
    """Runs the service in the foreground until SIGINT or SIGTERM; returns the exit code.

    Either signal stops it the same way: uvicorn finishes the requests in flight, then
    the store closes (final checkpoint, its witness copy, snapshot) and the exit code
    is 0.  A signal while the store opens is kept: the service stops right after.

    With `replica_of`, a PostgreSQL URL, it is a read replica of that journal
    (`service.replica`): `data` holds its tokens and the primary's `audit.pub`; it loads no
    files of its own (the journal has the primary's), and makes no admin token.  It keeps its
    own snapshot in `cache` (default `replica.default_cache`), never in `data`.
    With `worker`, this is one worker of `tracekb serve --workers` (`service.workers`),
    which says on stdout when it listens.  After each reply the event loop polls for the next
    request for up to `busy_poll` seconds (`service.busy_poll`; 0: it sleeps at once)."""
    import uvicorn

    # An engine thread comes back from Prolog needing the GIL while the event loop holds it;
    # with the default 5 ms switch interval it waits that long behind request parsing.  At
    # 0.1 ms the loop and the engine take turns promptly: ~25 % more asks/s (bench.http).
    sys.setswitchinterval(1e-4)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s %(message)s")
    data_dir = Path(data) if data is not None else None
    stop = _Stop()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        if replica_of is not None:
            assert data_dir is not None
            kb = KnowledgeBase(data_dir=data_dir, time_limit=time_limit, gmp=gmp, max_answer_bytes=max_answer_bytes,
                               store=replica_of, read_only=True,
                               snapshot_cache=cache if cache is not None else default_cache(replica_of, data_dir))
        elif worker is not None and not worker.writer:
            # A reader: its facts, ontologies and rules all come from the writer's journal, from
            # the writer's snapshot on (checked against the journal; it writes none).
            kb = KnowledgeBase(data_dir=data_dir, read_only=True, time_limit=time_limit, gmp=gmp,
                               max_answer_bytes=max_answer_bytes, store=store)
        else:
            kb = KnowledgeBase(data_dir=data_dir, ontologies=[*BUNDLED_ONTOLOGIES, *ontologies],
                               rules=[*BUNDLED_RULES, *rules], time_limit=time_limit, gmp=gmp, witness_dir=witness,
                               checkpoint_every=checkpoint_every, checkpoint_interval=checkpoint_interval,
                               max_answer_bytes=max_answer_bytes, store=store,
                               archive_after=archive_after)
        try:
            replica = None
            tokens: TokenStore | None = None
            if replica_of is not None:
                assert data_dir is not None
                replica = Replica(kb, replica_of, follow_interval, primary)
                kb.catch_up()  # checks the key and the journal before it serves
                tokens, where = replica_tokens(data_dir)
                held = f"a read replica of {redact(replica_of)} at entry {kb.tx}, tokens in {data_dir}"
            elif worker is None or worker.writer:
                tokens, where, created = admin_tokens(data_dir)
                if created is not None:
                    kb.record("token_created", "tracekb serve", f"token for {created!r} with role admin", role="local")
                held = f"data in {data_dir}" if data_dir else "in memory"
            if tokens is not None:  # a reader of --workers says nothing: the parent does
                if store is not None:
                    held += f", journal in {redact(store)}"
                print(f"tracekb: serving on http://{host}:{port} ({held}); {where}", file=sys.stderr, flush=True)
            # What start-up built (parsed ontologies, the app) lives as long as the process: frozen,
            # the collector stops re-scanning it, which took tens of ms off the p99 (bench.http).
            gc.collect()
            gc.freeze()
            if worker is None:
                assert tokens is not None
                signers = SignerStore(data_dir / "signers.json" if data_dir is not None else None)
                app: ASGIApp = create_app(kb, tokens, max_body_bytes=max_body_bytes, signers=signers, replica=replica)
                sockets = None
            else:
                assert data_dir is not None  # service.workers refuses --memory
                app, sockets = _worker_app(kb, worker, tokens, data_dir, max_body_bytes, host, port)
            server = stop.server = uvicorn.Server(uvicorn.Config(
                BusyPolling(app, busy_poll), host=host, port=port, loop="uvloop", http="httptools", log_level="info",
                access_log=False, server_header=False))
            server.should_exit = stop.requested
            if worker is not None:
                print("ready", flush=True)  # to the parent; connections wait in the backlog meanwhile
            server.run(sockets=sockets)
        finally:
            kb.close()  # signs the final checkpoint
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def _worker_app(kb: KnowledgeBase, worker: Worker, tokens: TokenStore | None, data_dir: Path, max_body_bytes: int,
                host: str, port: int) -> tuple[ASGIApp, list[socket.socket]]:
    """The app and listening sockets of one worker of `tracekb serve --workers`; `tokens` are
    the writer's (`admin_tokens`), a reader follows the file."""
    position = worker_roles.Position(worker.channel / worker_roles.POSITION_FILE)
    if worker.writer:
        assert tokens is not None
        signers = SignerStore(data_dir / "signers.json")
        app: ASGIApp = create_app(kb, tokens, max_body_bytes=max_body_bytes, signers=signers)
        path = worker.channel / worker_roles.WRITER_SOCKET
        app = worker_roles.PublishPosition(worker_roles.Private(app, path, kb.record, tokens.note_usage), kb, position)
        position.publish(kb.tx)
        sockets = [public_socket(host, port), private_socket(path)]
    else:
        tokens = TokenStore(data_dir / "tokens.json", follow=True)
        _environment_admin(tokens)
        client = worker_roles.writer_client(worker.channel)
        app = create_app(kb, tokens, max_body_bytes=max_body_bytes, reader=worker_roles.Reader(kb, position, client))
        app = worker_roles.Forward(app, client, READER_LOCAL, max_body_bytes)
        sockets = [public_socket(host, port)]
    return worker_roles.WorkerHeader(app, worker.index), sockets


def _environment_admin(tokens: TokenStore) -> None:
    secret = os.environ.get("TRACEKB_ADMIN_TOKEN")
    if secret:
        tokens.add_secret(ENV_ADMIN_NAME, "admin", secret, persist=False)


class _Stop:
    """The SIGINT and SIGTERM handler: stops the server, also when the signal came before it ran.

    uvicorn has handlers of its own while it serves; afterwards it restores these and
    raises the signal again, which with SIGTERM's default action killed the process
    before the store was closed.  Here that second delivery changes nothing."""

    def __init__(self) -> None:
        self.server: uvicorn.Server | None = None
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True
        if self.server is not None:
            self.server.should_exit = True
