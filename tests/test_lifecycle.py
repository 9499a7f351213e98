"""A data directory's life cycle, against the real `tracekb serve` and command line.

- `ask`, `report`, `verify` and `repl` leave a data directory exactly as they
  found it (no file created or changed, SQLite's `-wal` and `-shm` included)
  beside a running writer, after a clean stop, after a crash, and on a
  read-only mount.
- One writer at a time: a second one (`tracekb tell`, another `serve`) is
  refused with one line naming the holder's pid, and the service goes on; the
  lock goes with its process, also on SIGKILL.
- SIGTERM (docker stop, systemd, kill) and SIGINT stop the service cleanly: a
  final checkpoint, its witness copy, a snapshot, exit code 0.  SIGTERM leaves
  the repl as Ctrl-D does.
- `/health` answers 503 while the journal cannot commit.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import time
from collections.abc import Iterator
from contextlib import closing, contextmanager
from pathlib import Path

import httpx
import neem_data
import pexpect
import pytest
from server import TRACEKB, Server, free_port
from terminal import press_ctrl_d_until_it_leaves

from tracekb.kb.trail import audit
from tracekb.kb.trail.checkpoints import note_files

ADMIN = "lifecycle-admin-secret"
AUTH = {"Authorization": f"Bearer {ADMIN}"}


def tracekb(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TRACEKB), *args], capture_output=True, text=True, timeout=120)


def tell(url: str, query: str) -> int:
    with httpx.Client(base_url=url, headers=AUTH, timeout=30) as client:
        reply = client.post("/tell", json={"query": query})
    assert reply.status_code == 200, reply.text
    return reply.json()["tx"]


def fingerprint(root: Path) -> dict[str, tuple[int, int, int, str]]:
    """Every entry under root, root included: mode, size, mtime and a file's SHA-256."""
    found = {}
    for path in [root, *sorted(root.rglob("*"))]:
        st = path.lstat()
        digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""
        found[str(path.relative_to(root))] = (st.st_mode, st.st_size, st.st_mtime_ns, digest)
    return found


# -- read-only commands -----------------------------------------------------------------


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A cleanly stopped data directory holding a recorded episode; the episode's id."""
    root = tmp_path_factory.mktemp("recorded")
    with Server("--data", str(root / "data"), admin=ADMIN) as srv:
        episode = neem_data.record(srv.url, ADMIN, root / "outbox.sqlite").id
    return root / "data", episode


@contextmanager
def read_only_mount(source: Path, target: Path) -> Iterator[Path]:
    """source bind-mounted read-only at target (needs root); skips the test where that is not allowed."""
    target.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a read-only bind mount needs root")
    done = subprocess.run(["mount", "--bind", str(source), str(target)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot bind-mount here: {done.stderr.strip()}")
    try:
        subprocess.run(["mount", "-o", "remount,ro,bind", str(target)], check=True, capture_output=True)
        yield target
    finally:
        subprocess.run(["umount", "-l", str(target)], check=False)


@contextmanager
def store_in_state(state: str, base: Path, tmp_path: Path) -> Iterator[Path]:
    """A copy of `base` in `state`; while the block runs a writer serves it when `running`.

    `running` and `crashed` hold an acknowledged fact, `triple(late, p, o)`, told after the episode."""
    data = tmp_path / "data"
    shutil.copytree(base, data)
    if state == "stopped":
        yield data
        return
    if state == "backup-on-read-only-mount":
        assert tracekb("backup", str(tmp_path / "backup"), "--data", str(data)).returncode == 0
        with read_only_mount(tmp_path / "backup", tmp_path / "media") as media:
            yield media
        return
    srv = Server("--data", str(data), "--checkpoint-interval", "3600", admin=ADMIN).start()
    try:
        tell(srv.url, "triple(late, p, o)")
        if state == "running":
            yield data
            return
        assert srv.process is not None
        srv.process.kill()
        srv.process.wait(60)
    finally:
        srv.stop()
    assert (data / "journal.sqlite-wal").exists() and (data / "checkpoints" / "writer.open").exists()
    if state == "crashed":
        yield data
    else:
        with read_only_mount(data, tmp_path / "media") as media:
            yield media


@pytest.mark.parametrize("state", ["running", "stopped", "crashed", "backup-on-read-only-mount",
                                   "crashed-on-read-only-mount"])
def test_read_only_commands_leave_the_directory_as_they_found_it(recorded: tuple[Path, str], tmp_path: Path,
                                                                 state: str) -> None:
    base, episode = recorded
    with store_in_state(state, base, tmp_path) as data:
        before = fingerprint(data)
        # The fact told last is in the WAL of a running or crashed writer: it must be read.
        late = ", triple(late, p, o)" if state in ("running", "crashed", "crashed-on-read-only-mount") else ""
        asked = tracekb("ask", "is_episode(E)" + late, "--data", str(data))
        assert asked.returncode == 0, asked.stderr
        assert json.loads(asked.stdout)["truth"] == "true"
        verified = tracekb("verify", "--data", str(data))
        assert verified.returncode == 0 and verified.stdout.startswith("ok:"), verified.stderr
        page = tmp_path / "report.html"
        reported = tracekb("report", episode, "--html", str(page), "--data", str(data))
        assert reported.returncode == 0 and "sterility-test-7" in page.read_text(), reported.stderr
        child = pexpect.spawn(str(TRACEKB), ["repl", "--data", str(data)],
                              env=dict(os.environ, HOME=str(tmp_path), TERM="dumb"), encoding="utf-8", timeout=60,
                              dimensions=(40, 160))
        child.expect(r"\?- ")
        child.sendline("is_episode(E).")  # the one episode: no key to press for more
        child.expect(r"E = [^\r\n]+\.\r\n")
        child.expect(r"\?- ")
        press_ctrl_d_until_it_leaves(child)
        assert fingerprint(data) == before


def test_ask_does_not_load_an_ontology_into_a_directory_it_only_reads(tmp_path: Path) -> None:
    data = tmp_path / "data"
    assert tracekb("tell", "triple(a, p, o)", "--data", str(data)).returncode == 0
    ontology = next((Path(__file__).parents[1] / "ontology").glob("*.ttl"))
    asked = tracekb("ask", "triple(a, p, o)", "--data", str(data), "--ontology", str(ontology))
    assert asked.returncode == 2 and asked.stdout == ""
    [line] = asked.stderr.strip().splitlines()
    assert line.startswith("tracekb: ask only reads --data")


# -- one writer -----------------------------------------------------------------------


def test_a_second_writer_is_refused_with_the_holders_pid(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = Server("--data", str(data), admin=ADMIN).start()
    try:
        assert srv.process is not None
        holder = f"pid {srv.process.pid}"
        told = tracekb("tell", "triple(intruder, p, o)", "--data", str(data))
        assert told.returncode == 1 and told.stdout == ""
        [line] = told.stderr.strip().splitlines()
        assert line.startswith("tracekb: permission_error:") and holder in line
        second = subprocess.run([str(TRACEKB), "serve", "--data", str(data), "--port", str(free_port())],
                                env=dict(os.environ, TRACEKB_ADMIN_TOKEN=ADMIN), capture_output=True, text=True,
                                timeout=120)
        assert second.returncode == 1
        [line] = second.stderr.strip().splitlines()
        assert line.startswith("tracekb: permission_error:") and holder in line
        assert (data / "checkpoints" / "writer.open").exists(), "the refused writers left the marker alone"

        tx = tell(srv.url, "triple(served, p, o)")
        with httpx.Client(base_url=srv.url, headers=AUTH, timeout=30) as client:
            assert client.get("/health").json() == {"status": "ok", "gmp": False}
            assert client.post("/ask", json={"query": "triple(intruder, p, o)"}).json()["truth"] == "unknown"
            assert httpx.get(srv.url + "/metrics").status_code == 401, "its failed login is journaled"
            assert client.post("/tell", json={"query": "triple(next, p, o)"}).json()["tx"] == tx + 2
        asked = tracekb("ask", "triple(served, p, o)", "--data", str(data))
        assert asked.returncode == 0 and json.loads(asked.stdout)["truth"] == "true", "a reader works beside it"
        srv.process.kill()
        srv.process.wait(60)
    finally:
        srv.stop()
    told = tracekb("tell", "triple(after, p, o)", "--data", str(data))
    assert told.returncode == 0, "the OS dropped the killed writer's lock: " + told.stderr


# -- stopping -------------------------------------------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stop_signal_closes_the_store(tmp_path: Path, sig: signal.Signals) -> None:
    data, witness = tmp_path / "data", tmp_path / "witness"
    srv = Server("--data", str(data), "--witness", str(witness), "--checkpoint-interval", "3600",
                 admin=ADMIN).start()
    try:
        size = max(tell(srv.url, f"triple(s{i}, p, o)") for i in range(3))
        assert srv.process is not None
        srv.process.send_signal(sig)
        assert srv.process.wait(60) == 0
    finally:
        log = srv.stop()
    assert "Traceback" not in log
    final = f"{size:012d}.note"
    assert note_files(data / "checkpoints")[-1].name == final, "the final checkpoint covers every entry"
    assert (witness / final).read_bytes() == (data / "checkpoints" / final).read_bytes()
    assert not (data / "checkpoints" / "writer.open").exists()
    assert (data / "snapshot.kbs").is_file() and (data / "snapshot.kbs.sha256").is_file()
    report = audit.verify_store(data)
    assert report.ok and report.size == report.newest == size and not report.warnings, report.as_dict()


def test_sigterm_leaves_the_repl_with_exit_code_0(tmp_path: Path) -> None:
    data = tmp_path / "data"
    assert tracekb("tell", "triple(a, p, o)", "--data", str(data)).returncode == 0
    before = fingerprint(data)
    child = pexpect.spawn(str(TRACEKB), ["repl", "--data", str(data)], env=dict(os.environ, HOME=str(tmp_path),
                          TERM="dumb"), encoding="utf-8", timeout=30)
    child.expect(r"\?- ")
    child.kill(signal.SIGTERM)
    child.expect(pexpect.EOF)
    child.close()
    assert (child.exitstatus, child.signalstatus) == (0, None)
    assert "Traceback" not in (child.before or "")
    assert fingerprint(data) == before


# -- health -------------------------------------------------------------------------------


def test_health_reports_a_journal_that_cannot_commit(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = Server("--data", str(data), admin=ADMIN).start()
    try:
        with httpx.Client(base_url=srv.url, headers=AUTH, timeout=30) as client:
            tx = tell(srv.url, "triple(a, p, o)")
            # A writer that bypasses the lock (the sqlite3 shell, say) takes the next number.
            with closing(sqlite3.connect(data / "journal.sqlite")) as outsider:
                outsider.execute("INSERT INTO tx (seq, time, utc, actor, op, query, changes) "
                                 "VALUES (?, ?, '', 'outsider', 'tell', 'x', '[]')", (tx + 1, time.time()))
                outsider.commit()
            refused = client.post("/tell", json={"query": "triple(b, p, o)"})
            assert refused.status_code == 503 and "UNIQUE" in refused.json()["error"]["message"]
            for _ in range(2):  # every probe tries a commit, and it keeps failing
                health = client.get("/health")
                assert health.status_code == 503
                error = health.json()["error"]
                assert error["type"] == "system_error"
                assert error["message"].startswith("the journal cannot commit (since ") and "UNIQUE" in error["message"]
    finally:
        srv.stop()
