"""The audit trail: what every entry records, checkpoints, offline verification,
audit bundles, review signatures, --gmp, and the backup/restore drill.

Everything runs against the real engine and real SQLite; `tracekb verify`,
`backup` and `restore` run as the real command.
"""

from __future__ import annotations

import asyncio
import base64
import json
import sqlite3
import stat
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path

import httpx
import pytest
from server import start

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.engine import knowledge_base as kb_module
from tracekb.kb.trail import audit, merkle
from tracekb.kb.trail.checkpoints import key_hash, note_files, open_note, public_key_of
from tracekb.kb.trail.journal import FIELDS, canonical, rfc3339

TRACEKB = Path(sys.executable).with_name("tracekb")
TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
RFC3339_Z = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{6}Z"


def tracekb(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TRACEKB), *args], capture_output=True, text=True, timeout=120)


def edit(path: Path) -> closing[sqlite3.Connection]:
    """A connection to a journal behind TraceKB's back, closed (not only committed) on leaving
    `with`: one left to the garbage collector would delete the -wal and -shm files under a
    reader opened meanwhile."""
    return closing(sqlite3.connect(path, isolation_level=None))


def rows(data: Path) -> list[dict]:
    with edit(data / "journal.sqlite") as db:
        db.row_factory = sqlite3.Row
        return [dict(r) for r in db.execute("SELECT * FROM tx ORDER BY seq")]


def episode(kb: KnowledgeBase, name: str, actions: int = 2) -> list[str]:
    """Tells an episode with actions and ends it; returns its IRIs (episode first)."""
    e = f"tracebot:{name}"
    kb.tell(f"[triple({e}, rdf:type, soma:'Episode'), event_interval({e}, 10, _)]", actor="robot", role="controller")
    iris = [TB + name]
    for i in range(actions):
        a = f"tracebot:{name}_a{i}"
        kb.tell(f"[triple({a}, rdf:type, dul:'Action'), triple({e}, dul:hasConstituent, {a}), "
                f"event_interval({a}, {11 + i}, {12 + i})]", actor="robot", role="controller")
        iris.append(f"{TB}{name}_a{i}")
    kb.tell(f"event_interval({e}, _, 30)", actor="robot", role="controller")
    return iris


# -- what an entry records ------------------------------------------------------------


def test_every_entry_records_actor_role_utc_operation_values_and_reason(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(canister_1, color, white)", reason="seen", actor="robot-1", role="controller")
        kb.untell("triple(canister_1, color, X)", reason="mis-read", actor="robot-1", role="controller")
        kb.record("token_created", "root", "token for 'x' with role auditor", role="admin")
    told, untold, token = rows(data_dir)
    assert (told["actor"], told["role"], told["op"], told["reason"]) == ("robot-1", "controller", "project", "seen")
    assert (untold["op"], untold["reason"]) == ("unproject", "mis-read")
    assert (token["op"], token["role"], token["actor"]) == ("token_created", "admin", "root")
    import re

    assert all(re.fullmatch(RFC3339_Z, r["utc"]) for r in (told, untold, token))
    assert told["time"] < untold["time"] < token["time"]
    # The ended belief's old value is in the untell's entry: the fact, its scope and since when it was believed.
    assert "add(pos,canister_1,color,white,0.0,1.0Inf)" in told["changes"]
    believed_since = round(told["time"] * 1e6)
    assert f"end(pos,canister_1,color,white,0.0,1.0Inf,{believed_since})" in untold["changes"]


def test_canonical_entry_bytes_are_sorted_compact_json_of_the_row(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell('triple(s, p, "naïve \\"quoted\\" \\\\ text")', reason="ünïcode")
        kb.tell("triple(s, p, o)")
    for row in rows(data_dir):
        fields = {k: row[k] for k in FIELDS}
        expected = json.dumps(fields, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()
        assert canonical([row[k] for k in FIELDS]) == expected
        assert row["leaf"] == merkle.leaf_hash(expected)


def test_an_old_journal_is_migrated_and_verifies(data_dir):
    data_dir.mkdir()
    with edit(data_dir / "journal.sqlite") as db:
        db.execute("CREATE TABLE tx (seq INTEGER PRIMARY KEY, time REAL NOT NULL, utc TEXT NOT NULL, actor TEXT NOT NULL,"
                   " op TEXT NOT NULL, reason TEXT, query TEXT NOT NULL, changes TEXT NOT NULL)")
        db.execute("INSERT INTO tx VALUES (1, 1700000000.5, '2023-11-14T22:13:20.500000Z', 'local', 'project', NULL,"
                   " 'triple(a, p, b)', '[add(pos,a,p,b,0.0,1.0Inf)]')")
    with KnowledgeBase(data_dir=data_dir) as kb:
        assert kb.ask("triple(a, p, b)")["truth"] == "true"
        kb.tell("triple(c, p, d)", actor="robot", role="controller")
    old, new = rows(data_dir)
    assert old["role"] is None and new["role"] == "controller"
    assert old["leaf"] == merkle.leaf_hash(canonical([old[k] for k in FIELDS]))
    report = audit.verify_store(data_dir)
    assert report.ok, report.problems
    assert report.size == 2


def test_a_backwards_clock_step_is_journaled_and_flagged(data_dir, monkeypatch):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(before, p, o)")
        real = time.time
        monkeypatch.setattr(kb_module.time, "time", lambda: real() - 3600)
        kb.tell("triple(after, p, o)")
        kb.tell("triple(later, p, o)")
        monkeypatch.setattr(kb_module.time, "time", real)
    entries = rows(data_dir)
    assert [e["op"] for e in entries] == ["project", "clock_step", "project", "project"]
    assert "stepped back" in entries[1]["query"]
    assert [e["time"] for e in entries] == sorted({e["time"] for e in entries}), "times stay strictly increasing"
    report = audit.verify_store(data_dir)
    assert report.ok and any("clock stepped back" in w for w in report.warnings)
    line = tracekb("verify", "--data", str(data_dir))
    assert line.returncode == 0 and "wall clock stepped back" in line.stdout


# -- --gmp: ending a belief needs a reason -----------------------------------------------


def test_gmp_refuses_a_belief_ended_without_a_reason_and_changes_nothing(data_dir):
    with KnowledgeBase(data_dir=data_dir, gmp=True) as kb:
        kb.tell("triple(a, p, b)")
        kb.tell("[triple(ep, rdf:type, soma:'Episode'), event_interval(ep, 1, 2)]")
        before = (kb.tx, kb.statistics())
        for call, query in ((kb.untell, "triple(a, p, b)"), (kb.untell, "triple(nothing, p, q)"),
                            (kb.tell, "\\+ triple(a, p, b)"), (kb.tell, "event_interval(ep, _, 3)")):
            with pytest.raises(QueryError) as err:
                call(query)
            assert err.value.type == "domain_error" and "reason" in err.value.message
            with pytest.raises(QueryError):
                call(query, reason="   ")
        assert (kb.tx, kb.statistics()) == before
        assert kb.ask("triple(a, p, b)")["truth"] == "true"
        assert kb.ask("event_interval(ep, 1, 2)")["truth"] == "true"
        kb.tell("triple(c, p, d)")  # adding needs no reason
        kb.untell("triple(a, p, b)", reason="wrong canister")
        kb.tell("event_interval(ep, _, 3)", reason="end corrected")
        assert kb.ask("triple(a, p, b)")["truth"] == "unknown"
    assert [r["reason"] for r in rows(data_dir)][-2:] == ["wrong canister", "end corrected"]


def test_serve_gmp_answers_400_domain_error(tmp_path):
    srv = start("--data", str(tmp_path / "data"), "--gmp", admin="gmp-admin-secret")
    auth = {"Authorization": "Bearer gmp-admin-secret"}
    try:
        assert httpx.post(srv.url + "/tell", json={"query": "triple(a, p, b)"}, headers=auth).status_code == 200
        refused = httpx.post(srv.url + "/untell", json={"query": "triple(a, p, b)"}, headers=auth)
        assert refused.status_code == 400
        assert refused.json()["error"]["type"] == "domain_error"
        assert httpx.post(srv.url + "/ask", json={"query": "triple(a, p, b)"}, headers=auth).json()["truth"] == "true"
        done = httpx.post(srv.url + "/untell", json={"query": "triple(a, p, b)", "reason": "test"}, headers=auth)
        assert done.status_code == 200
    finally:
        srv.stop()
    entries = rows(tmp_path / "data")
    assert entries[-1]["op"] == "unproject" and entries[-1]["role"] == "admin"
    assert entries[-1]["actor"] == "admin (TRACEKB_ADMIN_TOKEN)"
    assert audit.verify_store(tmp_path / "data").ok


def test_the_service_journals_roles_and_refusals(tmp_path):
    srv = start("--data", str(tmp_path / "data"), admin="roles-admin-secret")
    auth = {"Authorization": "Bearer roles-admin-secret"}
    try:
        auditor = httpx.post(srv.url + "/tokens", json={"name": "inspector", "role": "auditor"}, headers=auth).json()
        as_auditor = {"Authorization": f"Bearer {auditor['token']}"}
        assert httpx.post(srv.url + "/tell", json={"query": "triple(a, p, b)"}, headers=as_auditor).status_code == 403
        assert httpx.post(srv.url + "/tell", json={"query": "triple(a, p, b)"},
                          headers={"Authorization": "Bearer nope"}).status_code == 401
    finally:
        srv.stop()
    by_op = {r["op"]: r for r in rows(tmp_path / "data")}
    assert by_op["token_created"]["role"] == "admin"
    assert (by_op["permission_denied"]["actor"], by_op["permission_denied"]["role"]) == ("inspector", "auditor")
    assert by_op["auth_failure"]["role"] == "anonymous"
    assert all(auditor["token"] not in r["query"] for r in rows(tmp_path / "data"))


def test_failed_logins_are_journaled_once_per_source_and_window_with_their_counts(data_dir):
    """service.auth_failures with the clock driven, over a real journal: no minute has to pass."""
    from tracekb.service.auth_failures import AuthFailures

    now = [1000.0]
    counted = []
    with KnowledgeBase(data_dir=data_dir) as kb:
        async def journal(op, detail):
            kb.record(op, "anonymous", detail, role="anonymous")

        async def drive():
            failures = AuthFailures(journal, window=60, max_sources=2, clock=lambda: now[0],
                                    on_failure=lambda: counted.append(1))
            for source in ("10.0.0.1", "10.0.0.1", "10.0.0.2", "10.0.0.3", "10.0.0.1"):
                await failures.failed(source, "POST /ask")  # the first opens the window [1000, 1060)
            now[0] = 1059.0                                 # still open
            await failures.flush_due()
            now[0] = 1060.0                                 # closed: its counts are written
            await failures.flush_due()
            await failures.failed("10.0.0.2", "GET /neems")  # [1060, 1120), one failure: no summary needed
            now[0] = 1125.0
            await failures.failed("10.0.0.2", "GET /neems")  # after it: a new window, the old one said it all
            await failures.failed("10.0.0.2", "GET /neems")
            now[0] = 1130.5
            await failures.close()                           # at shutdown, the open window's counts

        asyncio.run(drive())
    entries = [(r["op"], r["actor"], r["role"], r["query"]) for r in rows(data_dir)]
    assert entries[:2] == [("auth_failure", "anonymous", "anonymous", "POST /ask from 10.0.0.1"),
                           ("auth_failure", "anonymous", "anonymous", "POST /ask from 10.0.0.2")]
    assert entries[3] == ("auth_failure", "anonymous", "anonymous", "GET /neems from 10.0.0.2")
    assert entries[4] == ("auth_failure", "anonymous", "anonymous", "GET /neems from 10.0.0.2")
    assert [e[0] for e in entries] == ["auth_failure", "auth_failure", "auth_failure_summary",
                                       "auth_failure", "auth_failure", "auth_failure_summary"]
    assert json.loads(entries[2][3]) == {"from": rfc3339(1000), "until": rfc3339(1060), "failures": 5,
                                         "sources": {"10.0.0.1": 3, "10.0.0.2": 1}, "other_sources": 1}
    assert json.loads(entries[5][3]) == {"from": rfc3339(1125), "until": rfc3339(1130.5), "failures": 2,
                                         "sources": {"10.0.0.2": 2}, "other_sources": 0}
    assert len(counted) == 8


def test_the_journal_and_the_snapshot_are_private(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(a, p, b)")
    for name in ("journal.sqlite", "snapshot.kbs"):
        assert stat.S_IMODE((data_dir / name).stat().st_mode) == 0o600, name
    (data_dir / "journal.sqlite").chmod(0o644)  # as older versions made them
    (data_dir / "snapshot.kbs").chmod(0o644)
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(a, p, c)")
    for name in ("journal.sqlite", "snapshot.kbs"):
        assert stat.S_IMODE((data_dir / name).stat().st_mode) == 0o600, name


# -- checkpoints -------------------------------------------------------------------------


def test_checkpoints_every_n_entries_on_demand_at_episode_end_and_at_close(data_dir, tmp_path):
    witness = tmp_path / "witness"
    with KnowledgeBase(data_dir=data_dir, checkpoint_every=4, checkpoint_interval=3600, witness_dir=witness) as kb:
        for i in range(9):
            kb.tell(f"triple(s{i}, p, o)")
        assert [p.name for p in note_files(data_dir / "checkpoints")] == ["000000000004.note", "000000000008.note"]
        head = kb.checkpoint()
        assert head["size"] == 9 and (data_dir / "checkpoints" / "000000000009.note").read_text() == head["note"]
        episode(kb, "ep_cp", actions=0)  # 2 entries: the episode, then its end
        assert (data_dir / "checkpoints" / "000000000011.note").is_file(), "an episode end is checkpointed"
        kb.tell("triple(last, p, o)")
    sizes = [int(p.name[:12]) for p in note_files(data_dir / "checkpoints")]
    assert sizes == [4, 8, 9, 11, 12]
    assert [p.name for p in note_files(witness)] == [p.name for p in note_files(data_dir / "checkpoints")]
    assert (witness / "audit.pub").read_text() == (data_dir / "audit.pub").read_text()
    assert stat.S_IMODE((data_dir / "audit.key").stat().st_mode) == 0o600
    assert not (data_dir / "checkpoints" / "writer.open").exists()


def test_checkpoints_after_an_interval(data_dir):
    with KnowledgeBase(data_dir=data_dir, checkpoint_every=1000, checkpoint_interval=0.2) as kb:
        kb.tell("triple(a, p, b)")
        deadline = time.monotonic() + 60
        while not note_files(data_dir / "checkpoints") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert [p.name for p in note_files(data_dir / "checkpoints")] == ["000000000001.note"]


def test_a_checkpoint_is_a_c2sp_signed_note(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(a, p, b)")
        kb.tell("triple(c, p, d)")
        head = kb.checkpoint()
        leaves = [merkle.leaf_hash(canonical([r[k] for k in FIELDS])) for r in rows(data_dir)]
    key = public_key_of(data_dir)
    origin, size, root, blank, signature, end = head["note"].split("\n")
    assert origin.startswith("tracekb/") and size == "2" and blank == "" and end == ""
    assert base64.b64decode(root) == merkle.root(leaves) and head["root"] == merkle.root(leaves).hex()
    dash, name, blob = signature.split(" ")
    assert dash == "\u2014" and name == origin
    raw = base64.b64decode(blob)
    assert raw[:4] == key_hash(origin, key) and len(raw) == 4 + 64
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

    Ed25519PublicKey.from_public_bytes(key).verify(raw[4:], f"{origin}\n{size}\n{root}\n".encode())
    assert open_note(head["note"], key).size == 2


# -- verify ---------------------------------------------------------------------------------


def test_verify_passes_with_one_line_and_checks_a_witness_checkpoint(data_dir, tmp_path):
    witness = tmp_path / "witness"
    with KnowledgeBase(data_dir=data_dir, witness_dir=witness) as kb:
        for i in range(5):
            kb.tell(f"triple(s{i}, p, o)")
        kb.checkpoint()
        for i in range(5, 12):
            kb.tell(f"triple(s{i}, p, o)")
    done = tracekb("verify", "--data", str(data_dir), "--checkpoint", str(witness / "000000000005.note"))
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("\n") == 1 and done.stdout.startswith("ok: 12 entries")
    assert tracekb("verify", "--data", str(data_dir), "--checkpoint", str(witness)).returncode == 0
    # A checkpoint signed by another key is refused.
    other = tmp_path / "other"
    with KnowledgeBase(data_dir=other) as kb:
        kb.tell("triple(x, y, z)")
    failed = tracekb("verify", "--data", str(data_dir), "--checkpoint", str(other / "checkpoints" / "000000000001.note"))
    assert failed.returncode == 1 and failed.stdout == "" and failed.stderr.count("\n") == 1
    assert "no signature by this data directory's key" in failed.stderr


def test_verify_of_a_missing_directory_is_one_line(tmp_path):
    done = tracekb("verify", "--data", str(tmp_path / "nowhere"))
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "no journal" in done.stderr


def test_integrity_reports_the_tree(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(a, p, b)")
        status = kb.integrity()
        assert status["ok"] and status["size"] == 1 and status["problems"] == []
        assert status["warnings"], "the entry after the last checkpoint is noted while the writer runs"
        kb.checkpoint()
        status = kb.integrity()
        assert status["checkpoints"] == 1 and status["root"] == kb.checkpoint()["root"]
    with KnowledgeBase() as memory:
        assert memory.integrity()["ok"] is False


# -- audit bundles -------------------------------------------------------------------------


def test_bundles_prove_inclusion_and_reject_tampering(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        for i in range(13):
            kb.tell(f"triple(s{i}, p, o)")
        made = kb.audit_bundle([3, 7, 13])
        single = kb.inclusion_proof(5)
        key = public_key_of(data_dir)
    assert audit.verify_bundle(made) == [] and audit.verify_bundle(made, key) == []
    assert [e["seq"] for e in made["entries"]] == [3, 7, 13] and open_note(made["checkpoint"], key).size == 13
    assert audit.verify_bundle(single) == [] and single["entries"][0]["seq"] == 5
    changed = json.loads(json.dumps(made))
    changed["entries"][1]["entry"] = changed["entries"][1]["entry"].replace("s6", "s9")
    assert any("entry 7" in p for p in audit.verify_bundle(changed))
    moved = json.loads(json.dumps(made))
    moved["entries"][0]["path"] = moved["entries"][1]["path"]
    assert audit.verify_bundle(moved)
    forged = json.loads(json.dumps(made))
    forged["checkpoint"] = forged["checkpoint"].replace("\n13\n", "\n14\n")
    assert "signature" in audit.verify_bundle(forged)[0]
    assert audit.verify_bundle(made, b"\x00" * 32) == ["the audit bundle is signed by another key than the data directory's"]
    assert audit.verify_bundle({"nonsense": 1})
    offline = audit.bundle(data_dir, [1])
    assert audit.verify_bundle(offline, key) == []


# -- review signatures ----------------------------------------------------------------------


def test_signatures_bind_an_episodes_entries_and_copies_fail(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        first = episode(kb, "ep_one")
        second = episode(kb, "ep_two")
        seqs = kb.entries_mentioning(first)
        assert seqs == [1, 2, 3, 4], "the end entry names only the episode's interval, which counts"
        signed = kb.sign_episode(first[0], "approved", "qa-lead", "auditor", seqs, first)
        assert set(signed) >= {"tx", "utc", "digest", "meaning", "name"} and signed["meaning"] == "approved"
        listed = kb.signatures(first[0])
        assert [(s["name"], s["meaning"], s["valid"]) for s in listed] == [("qa-lead", "approved", True)]
        assert kb.signatures(second[0]) == []
        entry = kb.entry(signed["tx"])
        assert (entry["op"], entry["actor"], entry["role"]) == ("signature", "qa-lead", "auditor")
        with pytest.raises(QueryError) as err:  # first's entries are not second's
            kb.sign_episode(second[0], "reviewed", "qa-lead", "auditor", seqs, second)
        assert err.value.type == "domain_error"
        with pytest.raises(QueryError):
            kb.sign_episode(first[0], "liked", "qa-lead", "auditor", seqs, first)
    report = audit.verify_store(data_dir)
    assert report.ok and report.signatures == 1
    # The signature's record, copied onto the other episode, no longer verifies.
    detail = json.loads(entry["query"])
    copied = json.dumps({**detail, "episode": second[0], "iris": [second[0], *detail["iris"][1:]]})
    journal = kb_module.Journal(data_dir / "journal.sqlite", read_only=True)
    try:
        problem = audit.check_signature(entry["seq"], copied, lambda s: journal.leaves(s - 1, s).__next__()[0],
                                        lambda s: journal.row(s)[7:9])
    finally:
        journal.close()
    assert problem is not None and "another episode" in problem


# -- backup and restore --------------------------------------------------------------------------


def test_backup_and_restore_drill(data_dir, tmp_path):
    kb = KnowledgeBase(data_dir=data_dir, checkpoint_every=7)
    try:
        iris = episode(kb, "ep_backup")
        kb.sign_episode(iris[0], "reviewed", "auditor-1", "auditor", kb.entries_mentioning(iris), iris)
        for i in range(10):
            kb.tell(f"triple(s{i}, p, o)")
        # While the store is open (as under a running service): a consistent copy.
        made = tracekb("backup", str(tmp_path / "backup"), "--data", str(data_dir))
        assert made.returncode == 0, made.stderr
        size = kb.tx
    finally:
        kb.close()
    manifest = json.loads((tmp_path / "backup" / "backup.json").read_text())
    assert manifest["size"] == size
    assert tracekb("backup", str(tmp_path / "backup"), "--data", str(data_dir)).returncode == 1, "never over a backup"
    restored = tmp_path / "restored"
    done = tracekb("restore", str(tmp_path / "backup"), "--data", str(restored))
    assert done.returncode == 0, done.stderr
    assert f"{size} entries, root {manifest['root']}" in done.stdout
    again = tracekb("restore", str(tmp_path / "backup"), "--data", str(restored))
    assert again.returncode == 1 and "not empty" in again.stderr and again.stderr.count("\n") == 1
    assert stat.S_IMODE((restored / "audit.key").stat().st_mode) == 0o600
    report = audit.verify_store(restored)
    assert report.ok and (report.size, report.root.hex()) == (size, manifest["root"]) and report.signatures == 1
    with KnowledgeBase(data_dir=restored) as back:
        assert back.ask("triple(s9, p, o)")["truth"] == "true"
        assert back.ask(f"has_type('{iris[0]}', soma:'Episode')")["truth"] == "true"
        assert [s["valid"] for s in back.signatures(iris[0])] == [True]
        back.tell("triple(after_restore, p, o)")
    assert audit.verify_store(restored).ok


def test_restore_refuses_a_backup_that_does_not_verify(data_dir, tmp_path):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(a, p, b)")
        kb.tell("triple(c, p, d)")
    assert tracekb("backup", str(tmp_path / "backup"), "--data", str(data_dir)).returncode == 0
    with edit(tmp_path / "backup" / "journal.sqlite") as db:
        db.execute("UPDATE tx SET query = 'triple(a, p, x)' WHERE seq = 1")
    done = tracekb("restore", str(tmp_path / "backup"), "--data", str(tmp_path / "restored"))
    assert done.returncode == 1 and "does not verify" in done.stderr and done.stderr.count("\n") == 1
    assert not (tmp_path / "restored").exists()


def test_verify_export_checks_the_content_and_the_carried_inclusion_proofs(data_dir, tmp_path):
    from tracekb.kb.neem import exports

    with KnowledgeBase(data_dir=data_dir) as kb:
        episode(kb, "ep_export")
        made = exports.export(kb, "ep_export", "jsonld")
    export = tmp_path / "ep.jsonld"  # the JSON-LD carrier: the bundle under the top-level key "audit"
    export.write_bytes(made.content)
    done = tracekb("verify", "--export", str(export))
    assert done.returncode == 3 and done.stdout.count("\n") == 1 and "internally consistent only" in done.stdout
    pinned = tracekb("verify", "--export", str(export), "--data", str(data_dir))
    assert pinned.returncode == 0 and pinned.stdout.startswith("ok: the jsonld content of"), pinned.stderr
    assert "inclusion proofs verify" in pinned.stdout
    doc = json.loads(made.content)
    carried = doc["audit"]
    unsigned = {k: v for k, v in carried.items() if k != "export"}
    export.write_text(json.dumps({**doc, "audit": unsigned}))
    failed = tracekb("verify", "--export", str(export))
    assert failed.returncode == 1 and failed.stderr.count("\n") == 1 and "not signed" in failed.stderr
    carried["entries"][0]["entry"] = carried["entries"][0]["entry"].replace("ep_export", "ep_other")
    export.write_text(json.dumps(doc))
    failed = tracekb("verify", "--export", str(export))
    assert failed.returncode == 1 and failed.stderr.count("\n") == 1 and "inclusion proof" in failed.stderr
    for junk in ("not an export", "{not json", "# TRACEKB AUDIT BUNDLE BEGIN\n"):
        export.write_text(junk)
        unreadable = tracekb("verify", "--export", str(export))
        assert unreadable.returncode == 1 and unreadable.stderr.count("\n") == 1 and "Traceback" not in unreadable.stderr
    missing = tracekb("verify", "--export", str(tmp_path / "nowhere.ttl"), "--key", str(tmp_path / "no.pub"))
    assert missing.returncode == 1 and missing.stderr.count("\n") == 1 and "Traceback" not in missing.stderr


def test_a_start_after_an_out_of_band_append_journals_an_integrity_alert(data_dir):
    with KnowledgeBase(data_dir=data_dir) as kb:
        kb.tell("triple(a, p, b)")
    now = round(time.time(), 6)
    row = (2, now, rfc3339(now), "intruder", None, "project", None, "triple(x, p, o)", "[add(pos,x,p,o,0.0,1.0Inf)]")
    with edit(data_dir / "journal.sqlite") as db:
        db.execute("INSERT INTO tx (seq, time, utc, actor, role, op, reason, query, changes, leaf) "
                   "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", (*row, merkle.leaf_hash(canonical(row))))
    assert "appended outside TraceKB" in tracekb("verify", "--data", str(data_dir)).stderr
    with KnowledgeBase(data_dir=data_dir) as kb:
        assert kb.entry(3)["op"] == "integrity_alert" and "1 entries after the final checkpoint" in kb.entry(3)["query"]
    done = tracekb("verify", "--data", str(data_dir))
    assert done.returncode == 0 and "integrity alert" in done.stdout
