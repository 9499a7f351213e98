"""Issue 21: `tracekb serve --workers N`, one writer and read replicas on one port, against real
servers on free ports: read-your-writes on every worker, tokens, relayed replies, and a
reader or the writer killed.

Which worker a connection reaches is the kernel's choice (SO_REUSEPORT hashes its address),
so each test opens fresh connections until it has seen every worker, a bounded number of
times; the chance that 200 fresh connections all miss one of two workers is 2^-200.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
from server import READY_WITHIN, Server

from tracekb.service.auth import TokenStore
from tracekb.service.worker_roles import Position

TRACEKB = Path(sys.executable).with_name("tracekb")
ADMIN = "workers-admin-secret"
TRIES = 200  # fresh connections at most, to see every worker


def started(data: Path, *more: str) -> Server:
    """`tracekb serve --workers 2`, returned once both workers are ready."""
    srv = Server("--data", str(data), "--workers", "2", *more, admin=ADMIN).start()
    wait_for_log(srv, lambda log: "2 workers serving" in log)
    return srv


def wait_for_log(srv: Server, seen: Callable[[str], bool]) -> str:
    deadline = time.monotonic() + READY_WITHIN
    while time.monotonic() < deadline:
        log = srv.log.read_text()
        if seen(log):
            return log
        time.sleep(0.05)
    raise AssertionError(f"not in the log within {READY_WITHIN:.0f} s: {srv.log.read_text()[-3000:]}")


def pids(log: str, role: str) -> list[int]:
    """The pids of the workers of `role` that became ready, in order."""
    return [int(p) for p in re.findall(rf"worker \d \({role}, pid (\d+)\) ready", log)]


def call(srv: Server, method: str, path: str, body: dict | None = None, token: str = ADMIN,
         source: str | None = None) -> httpx.Response:
    """One request on a fresh connection (so on the worker the kernel picks for it), from
    `source` (an address of 127.0.0.0/8) when given."""
    transport = httpx.HTTPTransport(local_address=source) if source else None
    with httpx.Client(transport=transport, timeout=60) as http:
        return http.request(method, srv.url + path, json=body, headers={"Authorization": f"Bearer {token}"})


def worker(reply: httpx.Response) -> str:
    return reply.headers["tracekb-worker"]


def on_every_worker(srv: Server, send: Callable[[], httpx.Response], check: Callable[[httpx.Response], None],
                    workers: tuple[str, ...] = ("0", "1")) -> None:
    """`send` on fresh connections until each of `workers` answered; every reply is `check`ed."""
    seen: set[str] = set()
    for _ in range(TRIES):
        reply = send()
        check(reply)
        seen.add(worker(reply))
        if seen >= set(workers):
            return
    raise AssertionError(f"only workers {sorted(seen)} answered {TRIES} fresh connections")


def journal_ops(data: Path) -> list[tuple[str, str, str]]:
    """(actor, op, detail) of every journal entry."""
    with sqlite3.connect(f"{data.resolve().as_uri()}/journal.sqlite?mode=ro", uri=True) as db:
        return db.execute("SELECT actor, op, query FROM tx ORDER BY seq").fetchall()


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = started(tmp_path_factory.mktemp("workers") / "data")
    try:
        yield srv
    finally:
        srv.stop()


def test_both_workers_answer_asks_over_the_bundled_ontology(service: Server) -> None:
    # The reader loads no file: the bundled ontology reaches it through the writer's journal.
    def check(reply: httpx.Response) -> None:
        assert reply.status_code == 200, reply.text
        assert reply.json()["truth"] == "true"

    on_every_worker(service, lambda: call(service, "POST", "/ask",
                                          {"query": "triple(X, rdf:type, owl:'Class')", "limit": 1}), check)


class Connection:
    """A connection opened ahead of its one request, so that the request goes out at once
    (microseconds after the tell's reply, well within the readers' background catch-up turn)."""

    def __init__(self, srv: Server) -> None:
        self.sock = socket.create_connection(("127.0.0.1", srv.port), timeout=60)

    def post(self, path: str, body: dict) -> tuple[dict[str, str], dict]:
        """The reply's headers (lower case) and JSON body."""
        data = json.dumps(body).encode()
        self.sock.sendall(f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {ADMIN}\r\n"
                          f"Content-Type: application/json\r\nContent-Length: {len(data)}\r\n\r\n".encode() + data)
        reply = b""
        while b"\r\n\r\n" not in reply:
            reply += self.sock.recv(65536)
        head, _, rest = reply.partition(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        assert lines[0].split()[1] == "200", reply
        headers = {k.strip().lower(): v.strip() for k, v in (line.split(":", 1) for line in lines[1:])}
        while len(rest) < int(headers["content-length"]):
            rest += self.sock.recv(65536)
        self.sock.close()
        return headers, json.loads(rest)


def test_a_tell_is_seen_by_the_next_ask_on_any_worker(service: Server) -> None:
    tells_then_asks(service)


def test_read_your_writes_with_the_journal_in_postgresql(tmp_path: Path, pg_url: str) -> None:
    srv = started(tmp_path / "data", "--store", pg_url)
    try:
        tells_then_asks(srv)
    finally:
        srv.stop()


def tells_then_asks(service: Server) -> None:
    """Tells, each followed at once by an ask on another fresh connection, which must see it."""
    tells, asks = set(), set()
    for i in range(TRIES):
        teller, asker = Connection(service), Connection(service)
        told, _ = teller.post("/tell", {"query": f"triple(ryw{i}, p, o)"})
        asked, answer = asker.post("/ask", {"query": f"triple(ryw{i}, p, o)"})
        assert answer["truth"] == "true", (i, told["tracekb-worker"], asked["tracekb-worker"])
        tells.add(told["tracekb-worker"])
        asks.add(asked["tracekb-worker"])
        if i >= 20 and tells == asks == {"0", "1"}:
            break
    assert tells == asks == {"0", "1"}  # a tell relayed by the reader, and asks on the reader, both seen


def test_a_relayed_reply_is_the_writers(service: Server) -> None:
    replies: dict[str, tuple[int, str]] = {}

    def check(reply: httpx.Response) -> None:
        replies[worker(reply)] = (reply.status_code, reply.text)

    on_every_worker(service, lambda: call(service, "POST", "/tell", {"query": "triple(a, b"}), check)
    assert replies["0"] == replies["1"]
    assert replies["0"][0] == 400 and '"syntax_error"' in replies["0"][1]
    replies.clear()  # a query string goes along: the writer names the value it refused
    on_every_worker(service, lambda: call(service, "GET", "/neems?as_of=not-a-time"), check)
    assert replies["0"] == replies["1"]
    assert replies["0"][0] == 400 and "not-a-time" in replies["0"][1]


def test_a_token_created_works_on_every_worker_and_a_revoked_one_on_none(service: Server) -> None:
    made = call(service, "POST", "/tokens", {"name": "robot-w", "role": "controller"})
    assert made.status_code == 200, made.text
    secret = made.json()["token"]

    def accepted(reply: httpx.Response) -> None:
        assert reply.status_code == 200, reply.text

    on_every_worker(service, lambda: call(service, "POST", "/ask", {"query": "true"}, token=secret), accepted)
    on_every_worker(service, lambda: call(service, "POST", "/tell", {"query": "triple(by_robot_w, p, o)"},
                                          token=secret), accepted)
    assert call(service, "DELETE", "/tokens/robot-w", {"reason": "test"}).status_code == 200

    def refused(reply: httpx.Response) -> None:
        assert reply.status_code == 401 and reply.json()["error"]["type"] == "token_revoked", reply.text

    on_every_worker(service, lambda: call(service, "POST", "/ask", {"query": "true"}, token=secret), refused)


def test_a_failed_login_on_a_reader_is_journaled_by_the_writer(service: Server) -> None:
    def refused(reply: httpx.Response) -> None:
        assert reply.status_code == 401, reply.text

    on_every_worker(service, lambda: call(service, "POST", "/ask", {"query": "true"}, token="tkb_unknown",
                                          source="127.0.0.21"), refused)
    data = Path(service.args[service.args.index("--data") + 1])
    # Each worker journals the first failure from an address in its window: the reader's too.
    assert journal_ops(data).count(("anonymous", "auth_failure", "POST /ask from 127.0.0.21")) == 2


def test_the_private_routes_are_not_on_the_public_port(service: Server) -> None:
    def absent(reply: httpx.Response) -> None:
        assert reply.status_code == 404, reply.text

    on_every_worker(service, lambda: call(service, "POST", "/_workers/record",
                                          {"op": "x", "actor": "y", "detail": "z", "role": "admin"}), absent)


def asks_counted(reply: httpx.Response) -> float:
    assert reply.status_code == 200, reply.text
    found = re.search(r'^tracekb_requests_total\{endpoint="/ask",status="200"\} (\S+)$', reply.text, re.M)
    return float(found.group(1)) if found else 0.0


def test_metrics_on_any_worker_count_the_requests_of_all(service: Server) -> None:
    before = asks_counted(call(service, "GET", "/metrics"))
    sent = []

    def ask() -> httpx.Response:
        sent.append(1)
        return call(service, "POST", "/ask", {"query": "true"})

    on_every_worker(service, ask, lambda reply: None)
    # The GET /metrics before and these asks landed on both workers; every worker's sum has them all.
    counts = []
    on_every_worker(service, lambda: call(service, "GET", "/metrics"),
                    lambda reply: counts.append(asks_counted(reply)))
    assert set(counts) == {before + len(sent)}


def test_workers_need_a_data_directory_and_a_writer(tmp_path: Path) -> None:
    for args, line in ((["--memory", "--workers", "2"], "--workers needs --data"),
                       (["--workers", "0"], "--workers must be at least 1"),
                       (["--data", str(tmp_path), "--workers", "2", "--replica-of", "postgresql://kb@127.0.0.1/kb"],
                        "a --replica-of replica has none")):
        done = subprocess.run([str(TRACEKB), "serve", *args], capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and line in done.stderr, done.stderr


def test_a_replicas_token_store_follows_the_file(tmp_path: Path) -> None:
    path = tmp_path / "tokens.json"
    writer = TokenStore(path)
    secret, _ = writer.create("robot-1", "controller")
    follower = TokenStore(path, follow=True)
    late, _ = writer.create("robot-2", "auditor")
    assert follower.authenticate(late).name == "robot-2"  # created after the follower read the file
    writer.revoke("robot-1")
    with pytest.raises(Exception, match="revoked"):
        follower.authenticate(secret)
    writer.note_usage(follower.take_usage())
    writer.flush_usage()
    assert next(t for t in TokenStore(path).listing() if t["name"] == "robot-2")["last_used"] is not None
    with pytest.raises(RuntimeError):
        follower.create("robot-3", "controller")


def test_the_published_position_is_shared_and_never_goes_back(tmp_path: Path) -> None:
    Position.create(tmp_path / "position")
    writer, reader = Position(tmp_path / "position"), Position(tmp_path / "position")
    writer.publish(41)
    writer.publish(7)
    assert reader.read() == 41


@pytest.fixture
def failing(tmp_path: Path) -> Iterator[Server]:
    srv = started(tmp_path / "data")
    try:
        yield srv
    finally:
        srv.stop()


def test_a_killed_reader_is_started_again_and_serving_goes_on(failing: Server) -> None:
    log = failing.log.read_text()
    [reader] = pids(log, "reader")
    os.kill(reader, signal.SIGKILL)
    wait_for_log(failing, lambda log: f"worker 1 (reader, pid {reader}) exited" in log)
    for i in range(20):  # meanwhile the writer answers every connection, tells and asks
        assert call(failing, "POST", "/tell", {"query": f"triple(while_down{i}, p, o)"}).status_code == 200
    log = wait_for_log(failing, lambda log: len(pids(log, "reader")) == 2)
    assert pids(log, "reader")[1] != reader

    def sees_all(reply: httpx.Response) -> None:
        assert reply.status_code == 200 and reply.json()["solutions"][0]["N"] == 20, reply.text

    on_every_worker(failing, lambda: call(failing, "POST", "/ask", {
        "query": "findall(X, triple(X, p, o), L), length(L, N)"}), sees_all)


def test_a_killed_writer_loses_no_acknowledged_tell(failing: Server) -> None:
    data = Path(failing.args[failing.args.index("--data") + 1])
    acknowledged: list[str] = []
    stop = threading.Event()

    def tell_on() -> None:  # tells on fresh connections until told to stop; the acknowledged ones noted
        i = 0
        while not stop.is_set():
            name = f"fact{i}"
            i += 1
            try:
                reply = call(failing, "POST", "/tell", {"query": f"triple({name}, q, o)"})
            except httpx.TransportError:
                continue
            if reply.status_code == 200:
                acknowledged.append(name)

    teller = threading.Thread(target=tell_on)
    teller.start()
    while len(acknowledged) < 10:
        time.sleep(0.01)
    [writer] = pids(failing.log.read_text(), "writer")
    assert failing.process is not None
    parent = failing.process.pid
    # The parent held, the writer killed, and its lock taken here: the writer cannot come back
    # until the test lets it, so what happens meanwhile does not depend on how fast it restarts.
    os.kill(parent, signal.SIGSTOP)
    lock = None
    try:
        os.kill(writer, signal.SIGKILL)
        lock = os.open(data / "writer.lock", os.O_RDWR)
        deadline = time.monotonic() + READY_WITHIN
        while True:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                assert time.monotonic() < deadline, "the killed writer's lock was not dropped"
                time.sleep(0.01)
    finally:
        os.kill(parent, signal.SIGCONT)
    try:
        wait_for_log(failing, lambda log: f"worker 0 (writer, pid {writer}) exited" in log)
        stop.set()
        teller.join()
        for i in range(10):  # only the reader listens: tells are refused, nothing changed, asks go on
            refused = call(failing, "POST", "/tell", {"query": f"triple(refused{i}, q, o)"})
            assert refused.status_code == 503 and refused.json()["error"]["type"] == "system_error", refused.text
            assert worker(refused) == "1"
            assert call(failing, "POST", "/ask", {"query": f"triple({acknowledged[0]}, q, o)"}).json()["truth"] == "true"
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        os.close(lock)
    wait_for_log(failing, lambda log: len(pids(log, "writer")) == 2)
    assert call(failing, "POST", "/tell", {"query": "triple(after, q, o)"}).status_code == 200

    def all_there(reply: httpx.Response) -> None:
        assert reply.status_code == 200, reply.text
        present = {s["X"]["@id"].rsplit("#", 1)[-1].rsplit("/", 1)[-1] if isinstance(s["X"], dict) else s["X"]
                   for s in reply.json()["solutions"]}
        missing = set(acknowledged) - present
        assert not missing and "after" in present and not any(p.startswith("refused") for p in present), missing

    on_every_worker(failing, lambda: call(failing, "POST", "/ask", {"query": "triple(X, q, o)", "limit": 100000}),
                    all_there)
    failing.process.terminate()  # a clean stop of all: exit 0, and the journal verifies
    assert failing.process.wait(READY_WITHIN) == 0
    verified = subprocess.run([str(TRACEKB), "verify", "--data", str(data)], capture_output=True, text=True,
                              timeout=300)
    assert verified.returncode == 0, verified.stderr
