"""Faults against the audit trail: crashes in a burst of tells, tampering, a full disk.

- SIGKILL during a burst of concurrent tells, 20 times in a row (a writer
  process, then the real `tracekb serve`): every acknowledged entry is in the
  journal and the journal verifies after every kill.
- A flipped byte, a deleted row, swapped rows, a truncated file, a journal cut
  below a saved checkpoint, rows appended out of band, a forged checkpoint:
  `tracekb verify` exits 1 with one line for each.
- The disk fills up (a tmpfs mount, as root): tells fail with 503
  `system_error`, `/health` says so with 503, nothing acknowledged is lost,
  and the service is healthy and takes tells again once space returns.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
from server import Server

from tracekb.kb import KnowledgeBase
from tracekb.kb.trail import audit, merkle
from tracekb.kb.trail.journal import FIELDS, canonical, rfc3339

TRACEKB = Path(sys.executable).with_name("tracekb")

# Four threads tell distinct facts concurrently (group commit) and print
# "<name> <tx>" for each acknowledged tell.
WRITER = textwrap.dedent(
    """
    import sys, threading
    from tracekb.kb import KnowledgeBase

    kb = KnowledgeBase(data_dir=sys.argv[1], checkpoint_every=16)
    run = sys.argv[2]
    out = threading.Lock()
    print("open", flush=True)

    def burst(t):
        i = 0
        while True:
            name = f"r{run}_t{t}_{i}"
            tx = kb.tell(f"triple({name}, p, o)")["tx"]
            with out:
                print(name, tx, flush=True)
            i += 1

    threads = [threading.Thread(target=burst, args=(t,), daemon=True) for t in range(4)]
    for thread in threads:
        thread.start()
    threads[0].join()
    """
)


def journal_queries(data: Path) -> dict[int, str]:
    db = sqlite3.connect(f"{(data / 'journal.sqlite').resolve().as_uri()}?mode=ro", uri=True)
    try:
        return dict(db.execute("SELECT seq, query FROM tx"))
    finally:
        db.close()


def assert_acknowledged_present(data: Path, acked: dict[str, int]) -> None:
    queries = journal_queries(data)
    for name, tx in acked.items():
        assert queries.get(tx) == f"triple({name}, p, o)", f"acknowledged tell {name} (tx {tx}) lost"


def assert_verifies(data: Path) -> audit.Report:
    report = audit.verify_store(data)
    assert report.ok, report.problems
    return report


def kill_writer(data: Path, run: int, acks: int) -> dict[str, int]:
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(data), str(run)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    watchdog = threading.Timer(60.0, proc.kill)
    watchdog.start()
    acked: dict[str, int] = {}
    try:
        assert proc.stdout.readline() == "open\n", proc.stderr.read()[-2000:]
        while len(acked) < acks:
            line = proc.stdout.readline()
            assert line.endswith("\n"), f"writer died early: {proc.stderr.read()[-2000:]}"
            name, tx = line.split()
            acked[name] = int(tx)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        for line in proc.stdout.read().split("\n")[:-1]:  # acknowledged before the kill landed
            name, tx = line.split()
            acked[name] = int(tx)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return acked


def test_sigkill_in_a_burst_of_tells_20_times_loses_nothing_and_verifies(tmp_path):
    data = tmp_path / "data"
    rng = random.Random(5)
    acked: dict[str, int] = {}
    for run in range(18):
        acked |= kill_writer(data, run, acks=rng.randint(10, 60))
        assert_acknowledged_present(data, acked)
        assert_verifies(data)
    # The last two kills hit the real service, with HTTP clients telling concurrently.
    for run in (18, 19):
        acked |= kill_service(data, run)
        assert_acknowledged_present(data, acked)
        assert_verifies(data)
    with KnowledgeBase(data_dir=data) as kb:
        assert all(kb.ask(f"triple({name}, p, o)")["truth"] == "true" for name in acked)
    report = assert_verifies(data)
    assert report.warnings == [] and report.newest == report.size, "closing covers every entry with a checkpoint"


def kill_service(data: Path, run: int) -> dict[str, int]:
    srv = Server("--data", str(data), admin="faults-admin-secret").start()
    acked: dict[str, int] = {}
    lock = threading.Lock()
    stop = threading.Event()

    def burst(t: int) -> None:
        with httpx.Client(base_url=srv.url, headers={"Authorization": "Bearer faults-admin-secret"}) as client:
            i = 0
            while not stop.is_set():
                name = f"r{run}_h{t}_{i}"
                try:
                    reply = client.post("/tell", json={"query": f"triple({name}, p, o)"}, timeout=10)
                except httpx.TransportError:
                    return
                if reply.status_code == 200:
                    with lock:
                        acked[name] = reply.json()["tx"]
                i += 1

    threads = [threading.Thread(target=burst, args=(t,)) for t in range(4)]
    for thread in threads:
        thread.start()
    try:
        while True:
            with lock:
                if len(acked) >= 40:
                    break
            threading.Event().wait(0.01)
        assert srv.process is not None
        srv.process.kill()
        srv.process.wait()
    finally:
        stop.set()
        for thread in threads:
            thread.join()
        srv.stop()
    return acked


# -- tampering ----------------------------------------------------------------------------------

ENTRIES = 200


@pytest.fixture(scope="module")
def clean_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    data = tmp_path_factory.mktemp("clean") / "data"
    with KnowledgeBase(data_dir=data, checkpoint_every=50) as kb:
        for i in range(ENTRIES):
            kb.tell(f"triple(s{i}, p, o)", reason=f"step {i}")
    return data


@pytest.fixture
def store(clean_store: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "data"
    shutil.copytree(clean_store, copy)
    return copy


def sql(data: Path, *statements: str) -> None:
    db = sqlite3.connect(data / "journal.sqlite", isolation_level=None)
    try:
        for statement in statements:
            db.execute(statement)
    finally:
        db.close()


def flip_byte(data: Path) -> None:
    path = data / "journal.sqlite"
    raw = bytearray(path.read_bytes())
    at = raw.index(b"triple(s117, p, o)") + len("triple(s11")
    raw[at] ^= 0x01
    path.write_bytes(bytes(raw))


def swap_rows(data: Path) -> None:
    """Entries 30 and 31 trade places (each keeps its own content and leaf, under the other's seq)."""
    columns = [c for c in (*FIELDS, "leaf") if c != "seq"]
    db = sqlite3.connect(data / "journal.sqlite", isolation_level=None)
    try:
        a, b = (db.execute(f"SELECT {', '.join(columns)} FROM tx WHERE seq = ?", (s,)).fetchone() for s in (30, 31))
        sets = ", ".join(f"{c} = ?" for c in columns)
        db.execute(f"UPDATE tx SET {sets} WHERE seq = 30", b)
        db.execute(f"UPDATE tx SET {sets} WHERE seq = 31", a)
    finally:
        db.close()


def truncate_file(data: Path) -> None:
    path = data / "journal.sqlite"
    os.truncate(path, path.stat().st_size // 2)


def append_plain_row(data: Path) -> None:
    sql(data, f"INSERT INTO tx (seq, time, utc, actor, op, reason, query, changes) VALUES ({ENTRIES + 1}, "
              f"4102444800.0, '{rfc3339(4102444800.0)}', 'intruder', 'project', NULL, 'triple(x, p, o)', "
              f"'[add(pos,x,p,o,0.0,1.0Inf)]')")


def append_row_with_its_leaf(data: Path) -> None:
    row = (ENTRIES + 1, 4102444800.0, rfc3339(4102444800.0), "intruder", "controller", "project", None,
           "triple(x, p, o)", "[add(pos,x,p,o,0.0,1.0Inf)]")
    db = sqlite3.connect(data / "journal.sqlite", isolation_level=None)
    try:
        db.execute("INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes, leaf) "
                   "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", (*row, merkle.leaf_hash(canonical(row))))
    finally:
        db.close()


def forge_checkpoint(data: Path) -> None:
    note = data / "checkpoints" / f"{ENTRIES:012d}.note"
    text = note.read_text()
    note.write_text(text.replace(f"\n{ENTRIES}\n", f"\n{ENTRIES - 1}\n"))


def rewrite_history(data: Path) -> None:
    """Changes an entry and recomputes its leaf: only the signed checkpoints catch it."""
    db = sqlite3.connect(data / "journal.sqlite", isolation_level=None)
    try:
        row = list(db.execute("SELECT " + ", ".join(FIELDS) + " FROM tx WHERE seq = 77").fetchone())
        row[FIELDS.index("reason")] = "nothing happened"
        db.execute("UPDATE tx SET reason = ?, leaf = ? WHERE seq = 77",
                   (row[FIELDS.index("reason")], merkle.leaf_hash(canonical(row))))
    finally:
        db.close()


TAMPERING: dict[str, tuple[Callable[[Path], None], str]] = {
    "flipped-byte": (flip_byte, "entry 118 was changed"),
    "deleted-row": (lambda d: sql(d, "DELETE FROM tx WHERE seq = 100"), "entry 100 is missing"),
    "swapped-rows": (swap_rows, "entry 30"),
    "truncated-file": (truncate_file, "journal"),
    "truncated-below-checkpoint": (lambda d: sql(d, f"DELETE FROM tx WHERE seq > {ENTRIES - 20}"),
                                   f"covers {ENTRIES}"),
    "appended-row": (append_plain_row, "written outside TraceKB"),
    "appended-row-with-leaf": (append_row_with_its_leaf, "appended outside TraceKB"),
    "rewritten-entry": (rewrite_history, "does not match saved checkpoint"),
    "forged-checkpoint": (forge_checkpoint, "bad signature"),
}


@pytest.mark.parametrize("fault", TAMPERING)
def test_verify_detects_tampering_with_one_line(store, fault):
    damage, expected = TAMPERING[fault]
    assert subprocess.run([str(TRACEKB), "verify", "--data", str(store)], capture_output=True).returncode == 0
    damage(store)
    done = subprocess.run([str(TRACEKB), "verify", "--data", str(store)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert done.stdout == ""
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("tracekb: "), done.stderr
    assert expected in done.stderr, done.stderr
    assert "Traceback" not in done.stderr


def test_a_witness_copy_catches_a_journal_cut_with_its_checkpoints(store, tmp_path):
    from tracekb.kb.trail.checkpoints import export_witness

    witness = tmp_path / "witness"
    assert export_witness(store, witness) == 1 + ENTRIES // 50
    sql(store, f"DELETE FROM tx WHERE seq > {ENTRIES - 50}")
    for note in (store / "checkpoints").glob("*.note"):
        if int(note.name[:12]) > ENTRIES - 50:
            note.unlink()
    (store / "checkpoints" / "frontier.json").unlink()
    # Cut together with its checkpoints, the store alone looks whole ...
    assert subprocess.run([str(TRACEKB), "verify", "--data", str(store)], capture_output=True).returncode == 0
    # ... but not against the witness copy.
    done = subprocess.run([str(TRACEKB), "verify", "--data", str(store), "--checkpoint", str(witness)],
                          capture_output=True, text=True)
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "truncated" in done.stderr


# -- a full disk ----------------------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 16 MiB tmpfs (needs root, as in CI); skipped where mounting is not allowed."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(mount)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(path: Path) -> None:
    """Writes zeros into path until the file system is full (down to its last block)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        for chunk in (1 << 20, 1 << 12, 1 << 9):
            while True:
                try:
                    if os.write(fd, b"\0" * chunk) < chunk:
                        break
                except OSError:
                    break
    finally:
        os.close(fd)


def test_a_full_disk_fails_tells_clearly_loses_nothing_and_recovers(small_disk):
    data = small_disk / "data"
    srv = Server("--data", str(data), admin="disk-admin-secret").start()
    auth = {"Authorization": "Bearer disk-admin-secret"}
    acked: dict[str, int] = {}
    try:
        with httpx.Client(base_url=srv.url, headers=auth, timeout=30) as client:
            def tell(name: str) -> httpx.Response:
                reply = client.post("/tell", json={"query": f"triple({name}, p, '{'x' * 2000}')"})
                if reply.status_code == 200:
                    acked[name] = reply.json()["tx"]
                return reply

            for i in range(20):
                assert tell(f"before_{i}").status_code == 200
            filler = small_disk / "filler"
            fill(filler)
            failures = []
            for i in range(400):
                reply = tell(f"full_{i}")
                if reply.status_code != 200:
                    failures.append(reply)
                if len(failures) >= 5:
                    break
            assert failures, "the disk never filled up"
            for reply in failures:
                assert reply.status_code == 503
                error = reply.json()["error"]
                assert error["type"] == "system_error" and "full" in error["message"]
            health = client.get("/health")
            assert health.status_code == 503 and "full" in health.json()["error"]["message"]
            filler.unlink()
            assert client.get("/health").status_code == 200, "healed without a tell: its probe commits"
            for i in range(20):
                assert tell(f"after_{i}").status_code == 200, "the service takes tells again"
            answer = client.post("/ask", json={"query": "triple(after_19, p, X)"}).json()
            assert answer["truth"] == "true"
    finally:
        srv.stop()
    queries = journal_queries(data)
    for name, tx in acked.items():
        assert queries[tx].startswith(f"triple({name}, p, ")
    assert len(set(acked.values())) == len(acked)
    assert_verifies(data)
    recovered = [q for q in queries.values() if q.startswith("journal commits failed from ")]
    assert len(recovered) == 1 and "full" in recovered[0], "the audit trail shows the outage"
    with KnowledgeBase(data_dir=data) as kb:
        assert all(kb.ask(f"triple({name}, p, X)")["truth"] == "true" for name in acked)
        assert kb.ask("triple(full_399, p, X)")["truth"] == "unknown" or "full_399" in acked
