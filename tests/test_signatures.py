"""Issue 18, item 2: electronic signatures as Part 11 §11.50/§11.200 expect, against a real server.

A signature needs the signer to re-authenticate (a credential of their own, distinct from the
API token); repeated failures lock the signer and each is journaled; the manifestation (printed
name, UTC time, meaning) shows wherever the record is shown; a request body cannot be reused for
another record; and the same signature twice is idempotent.  The KDF runs at its production
cost, so these tests hash few passwords; the lockout window is driven by an injected clock.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import sqlite3
import stat
import subprocess
import sys
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path

import httpx
import neem_data
import pexpect
import pytest
import rdflib
from server import Server

from tracekb.client import AsyncKBClient, KBClient, KBError
from tracekb.kb.neem.exports.bundle import carried
from tracekb.kb.trail import audit
from tracekb.service import signers as signer_module
from tracekb.service.signers import Locked, SignerStore, Unauthenticated

TRACEKB = Path(sys.executable).with_name("tracekb")
ADMIN = "signatures-admin-secret"
PASSWORD = "correct horse battery"
RFC3339_Z = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{6}Z"


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, neem_data.Recorded, neem_data.Recorded, str, Path]]:
    """A server with two recorded episodes, an auditor's token and the signer `ada`."""
    root = tmp_path_factory.mktemp("signatures")
    srv = Server("--data", str(root / "data"), admin=ADMIN).start()
    try:
        first = neem_data.record(srv.url, ADMIN, root / "outbox.sqlite")
        second = neem_data.record(srv.url, ADMIN, root / "outbox.sqlite", name="sterility-test-8")
        with KBClient(srv.url, ADMIN) as kb:
            auditor = kb.create_token("qa-workstation-3", "auditor").token
            kb.create_signer("ada", "Dr. Ada Auditor", PASSWORD, reason="QA lead, trained 2026-12-01")
        yield srv, first, second, auditor, root / "data"
    finally:
        srv.stop()


def journal(data: Path) -> list[tuple[int, str, str, str | None, str]]:
    """(seq, actor, op, reason, detail) of every entry."""
    with sqlite3.connect(f"{data.resolve().as_uri()}/journal.sqlite?mode=ro", uri=True) as db:
        return db.execute("SELECT seq, actor, op, reason, query FROM tx ORDER BY seq").fetchall()


def post(srv: Server, path: str, body: dict, token: str) -> httpx.Response:
    return httpx.post(srv.url + path, json=body, headers={"Authorization": f"Bearer {token}"}, timeout=60)


def body(rec: neem_data.Recorded, password: str = PASSWORD, signer: str = "ada", meaning: str = "reviewed") -> dict:
    return {"meaning": meaning, "episode": rec.id, "signer": signer, "password": password}


def test_signing_needs_the_signers_password_and_journals_person_and_program(served) -> None:
    srv, first, _, auditor, data = served
    assert post(srv, f"/neems/{first.id}/sign", {"meaning": "reviewed"}, auditor).status_code == 400  # token alone
    wrong = post(srv, f"/neems/{first.id}/sign", body(first, "not the password"), auditor)
    assert (wrong.status_code, wrong.json()["error"]["type"]) == (403, "signature_authentication_error")
    with KBClient(srv.url, auditor) as kb:
        signed = kb.sign(first.id, "reviewed", signer="ada", password=PASSWORD)
    assert signed["printed_name"] == "Dr. Ada Auditor" and signed["signer"] == "ada"
    assert signed["name"] == signed["program"] == "qa-workstation-3" and signed["existing"] is False
    assert re.fullmatch(RFC3339_Z, signed["signed"]) and signed["meaning"] == "reviewed"
    assert signed["text"] == f"Dr. Ada Auditor (ada), reviewed, {signed['signed']}"
    seq, actor, op, _, detail = journal(data)[signed["tx"] - 1]
    assert (seq, actor, op) == (signed["tx"], "qa-workstation-3", "signature")
    entry = json.loads(detail)
    assert (entry["signer"], entry["printed_name"], entry["episode"]) == ("ada", "Dr. Ada Auditor", first.episode)
    # the failure before it is on the trail, with the count; no password is anywhere in the journal
    failures = [e for e in journal(data) if e[2] == "signature_failure" and "'ada'" in e[4]]
    assert failures and "wrong password, 1 of 5 consecutive" in failures[0][4]
    assert not any(PASSWORD in (e[4] or "") or "not the password" in (e[4] or "") for e in journal(data))
    assert PASSWORD not in srv.log.read_text()
    listed = {s["signer"]: s for s in httpx.get(srv.url + "/signers", headers={"Authorization": f"Bearer {ADMIN}"},
                                                timeout=30).json()["signers"]}
    assert listed["ada"]["failures"] == 0  # the right password reset the count


def test_the_same_signature_again_is_idempotent(served) -> None:
    srv, first, _, auditor, data = served
    with KBClient(srv.url, auditor) as kb:
        one = kb.sign(first.id, "approved", signer="ada", password=PASSWORD)
        size = len(journal(data))
        again = kb.sign(first.id, "approved", signer="ada", password=PASSWORD)
        assert len(journal(data)) == size  # nothing journaled
        assert again["existing"] is True and again["tx"] == one["tx"] and again["digest"] == one["digest"]
        # a wrong password is still refused: the duplicate does not skip re-authentication
        with pytest.raises(KBError) as refused:
            kb.sign(first.id, "approved", signer="ada", password="not the password")
        assert refused.value.status == 403
        approved = [s for s in kb.signatures(first.id)["signatures"] if s["meaning"] == "approved"]
        assert len(approved) == 1
        # the record changes (a new fact about the episode): the same signature is a new one
        with KBClient(srv.url, ADMIN) as admin:
            admin.tell(f"triple('{first.episode}', rdfs:comment, \"re-checked\")", reason="note")
        changed = kb.sign(first.id, "approved", signer="ada", password=PASSWORD)
        assert changed["existing"] is False and changed["tx"] > one["tx"] and changed["digest"] != one["digest"]


def test_a_request_body_cannot_be_reused_for_another_record(served) -> None:
    srv, first, second, auditor, data = served
    size = len(journal(data))
    replayed = post(srv, f"/neems/{second.id}/sign", body(first), auditor)  # first's body, second's path
    assert (replayed.status_code, replayed.json()["error"]["type"]) == (400, "domain_error")
    iri = post(srv, f"/neems/{second.id}/sign", {**body(first), "episode": first.episode}, auditor)
    assert iri.status_code == 400
    assert len(journal(data)) == size  # refused before the password was checked: nothing to journal
    with KBClient(srv.url, auditor) as kb:
        assert kb.signatures(second.id)["signatures"] == []
        record = kb.signatures(first.id)["record"]
        # bound to the record as reviewed: a digest that is not the record's now is refused
        with pytest.raises(KBError) as stale:
            kb.sign(first.id, "reviewed", signer="ada", password=PASSWORD, digest="0" * 64)
        assert (stale.value.status, stale.value.type) == (409, "conflict_error")
        made = kb.sign(first.id, "approved", signer="ada", password=PASSWORD, digest=record["digest"])
        assert made["digest"] == record["digest"]
    # a signature entry presented for the other episode does not verify (the binding, offline)
    _, _, _, _, detail = journal(data)[made["tx"] - 1]
    moved = json.loads(detail)
    moved["episode"] = second.episode
    moved["iris"] = [second.episode, *moved["iris"][1:]]
    leaves = {e[0]: e for e in journal(data)}
    problem = audit.check_signature(made["tx"], json.dumps(moved), lambda q: _leaf(data, q),
                                    lambda q: (leaves[q][4], _changes(data, q)))
    assert problem is not None


def _leaf(data: Path, seq: int) -> bytes:
    from tracekb.kb.trail.journal import canonical
    from tracekb.kb.trail.merkle import leaf_hash

    with sqlite3.connect(f"{data.resolve().as_uri()}/journal.sqlite?mode=ro", uri=True) as db:
        row = db.execute("SELECT seq, time, utc, actor, role, op, reason, query, changes FROM tx WHERE seq = ?",
                         (seq,)).fetchone()
    return leaf_hash(canonical(row))


def _changes(data: Path, seq: int) -> str:
    with sqlite3.connect(f"{data.resolve().as_uri()}/journal.sqlite?mode=ro", uri=True) as db:
        return db.execute("SELECT changes FROM tx WHERE seq = ?", (seq,)).fetchone()[0]


def test_five_failures_lock_the_signer_until_an_admin_unlocks_it(served) -> None:
    srv, first, _, auditor, data = served
    with KBClient(srv.url, ADMIN) as admin:
        admin.create_signer("bob", "Bob Reviewer", "bobs password 1")
    statuses = [post(srv, f"/neems/{first.id}/sign", body(first, f"guess {i}", "bob"), auditor).status_code
                for i in range(5)]
    assert statuses == [403, 403, 403, 403, 423]  # the fifth locks it
    locked = post(srv, f"/neems/{first.id}/sign", body(first, "bobs password 1", "bob"), auditor)
    assert (locked.status_code, locked.json()["error"]["type"]) == (423, "signer_locked")  # even the right one
    entries = journal(data)
    counted = [e[4] for e in entries if e[2] == "signature_failure" and "'bob'" in e[4] and "consecutive" in e[4]]
    assert [c.split("wrong password, ")[1] for c in counted] == [f"{i} of 5 consecutive" for i in range(1, 6)]
    assert [e for e in entries if e[2] == "signer_locked" and "'bob'" in e[4]]
    # the attempt on the locked signer takes the bounded path, naming the program and why
    assert any(e[2] == "signature_failure" and "signer_locked 'bob'" in e[4] and "qa-workstation-3" in e[4]
               for e in entries)
    with KBClient(srv.url, ADMIN) as admin:
        assert {s.signer: s.state for s in admin.list_signers()}["bob"] == "locked"
        with pytest.raises(KBError) as not_admin, KBClient(srv.url, auditor) as kb:
            kb.unlock_signer("bob", "self-service")
        assert not_admin.value.status == 403
        info = admin.unlock_signer("bob", "identity checked by phone")
        assert info.state == "active" and info.failures == 0
    unlocked = [e for e in journal(data) if e[2] == "signer_unlocked" and "'bob'" in e[4]]
    assert unlocked and unlocked[0][1] == "admin (TRACEKB_ADMIN_TOKEN)" and unlocked[0][3] == "identity checked by phone"
    with KBClient(srv.url, auditor) as kb:
        assert kb.sign(first.id, "reviewed", signer="bob", password="bobs password 1")["printed_name"] == "Bob Reviewer"


def test_the_lockout_window_with_a_driven_clock(tmp_path: Path) -> None:
    now = [1000.0]
    store = SignerStore(tmp_path / "signers.json", clock=lambda: now[0], max_failures=3, window=60.0)
    store.create("cy", "Cy Checker", "cys password")
    for _ in range(2):
        with pytest.raises(Unauthenticated):
            store.authenticate("cy", "wrong password")
    now[0] += 61  # past the window of the first failure: the count starts again
    for expected in (1, 2):
        with pytest.raises(Unauthenticated) as failed:
            store.authenticate("cy", "wrong password")
        assert failed.value.outcome.failures == expected and not failed.value.outcome.locked_now
    with pytest.raises(Unauthenticated) as third:
        store.authenticate("cy", "wrong password")
    assert third.value.outcome.locked_now
    with pytest.raises(Locked):
        store.authenticate("cy", "cys password")
    now[0] += 10 * 86400  # no timed unlock: only an admin unlocks
    with pytest.raises(Locked):
        store.authenticate("cy", "cys password")
    # survives a restart, stored privately and without the password
    again = SignerStore(tmp_path / "signers.json", clock=lambda: now[0], max_failures=3, window=60.0)
    assert {s["signer"]: s["state"] for s in again.listing()} == {"cy": "locked"}
    assert stat.S_IMODE(os.stat(tmp_path / "signers.json").st_mode) == 0o600
    stored = (tmp_path / "signers.json").read_text()
    assert "cys password" not in stored and '"algorithm": "argon2id"' in stored
    assert again.unlock("cy") == 3
    assert again.authenticate("cy", "cys password") == ("cy", "Cy Checker")


def test_the_kdf_is_argon2id_at_the_production_cost() -> None:
    kdf, digest = signer_module.hash_password("some password")
    assert kdf["algorithm"] == "argon2id" and kdf["memory_cost"] >= 19456 and kdf["iterations"] >= 2
    again, same = signer_module.hash_password("some password")
    assert again["salt"] != kdf["salt"] and same != digest  # salted


def test_signer_administration_and_errors(served) -> None:
    srv, first, _, auditor, data = served

    def admin(method: str, path: str, payload: dict | None = None, token: str = ADMIN) -> httpx.Response:
        return httpx.request(method, srv.url + path, json=payload, headers={"Authorization": f"Bearer {token}"},
                             timeout=60)

    assert admin("GET", "/signers", token=auditor).status_code == 403
    assert admin("POST", "/signers", {"signer": "x", "printed_name": "X", "password": "long enough"},
                 token=auditor).status_code == 403
    taken = admin("POST", "/signers", {"signer": "ada", "printed_name": "Someone Else", "password": "long enough"})
    assert (taken.status_code, taken.json()["error"]["type"]) == (409, "conflict_error")
    short = admin("POST", "/signers", {"signer": "dee", "printed_name": "Dee", "password": "short"})
    assert short.status_code == 400
    made = admin("POST", "/signers", {"signer": "dee", "printed_name": "Dee Disabled", "password": "dees password",
                                      "reason": "temporary"})
    assert made.status_code == 200 and made.json()["state"] == "active" and "dees password" not in made.text
    assert admin("DELETE", "/signers/dee", {}).status_code == 400  # a reason is required
    assert admin("DELETE", "/signers/dee", {"reason": "left the company"}).json()["state"] == "disabled"
    assert admin("DELETE", "/signers/dee", {"reason": "again"}).status_code == 409
    assert admin("DELETE", "/signers/nobody", {"reason": "x"}).status_code == 404
    disabled = post(srv, f"/neems/{first.id}/sign", body(first, "dees password", "dee"), auditor)
    assert (disabled.status_code, disabled.json()["error"]["type"]) == (403, "signer_disabled")
    unknown = post(srv, f"/neems/{first.id}/sign", body(first, PASSWORD, "nobody"), auditor)
    assert unknown.status_code == 403 and unknown.json() == post(
        srv, f"/neems/{first.id}/sign", body(first, "wrong one!", "ada"), auditor).json()  # ids are not told apart
    ops = [(e[2], e[3]) for e in journal(data) if "'dee'" in e[4]]
    assert ("signer_created", "temporary") in ops and ("signer_disabled", "left the company") in ops
    listing = admin("GET", "/signers").text
    assert "dees password" not in listing and '"hash"' not in listing and "salt" not in listing


def test_the_signer_changes_their_own_password(served) -> None:
    srv, first, _, auditor, data = served
    with KBClient(srv.url, ADMIN) as admin:
        admin.create_signer("eve", "Eve Examiner", "eves first password")
    with KBClient(srv.url, auditor) as kb:
        with pytest.raises(KBError) as wrong:
            kb.change_signer_password("eve", "not eves password", "eves second password")
        assert wrong.value.status == 403
        assert kb.change_signer_password("eve", "eves first password", "eves second password").state == "active"
        with pytest.raises(KBError):
            kb.sign(first.id, "reviewed", signer="eve", password="eves first password")
        assert kb.sign(first.id, "reviewed", signer="eve", password="eves second password")["signer"] == "eve"
    assert [e for e in journal(data) if e[2] == "signer_password_changed" and "'eve'" in e[4]]


def test_the_manifestation_shows_wherever_the_record_is_shown(served) -> None:
    srv, first, _, auditor, _ = served
    with KBClient(srv.url, auditor) as kb:
        signed = kb.sign(first.id, "reviewed", signer="ada", password=PASSWORD)  # existing or new
        shown = [s for s in kb.signatures(first.id)["signatures"] if s["tx"] == signed["tx"]]
        assert shown and shown[0]["printed_name"] == "Dr. Ada Auditor" and shown[0]["valid"]
        tree = kb.neem(first.id)
        assert any(s["tx"] == signed["tx"] and s["text"] == signed["text"] for s in tree["signatures"])
        before = datetime.fromisoformat(signed["signed"].replace("Z", "+00:00")).timestamp() - 0.001
        assert signed["tx"] not in [s["tx"] for s in kb.neem(first.id, as_of=before)["signatures"]]
        page = kb.report(first.id)
        assert "Dr. Ada Auditor" in page and signed["signed"] in page and "(signer ada, through qa-workstation-3)" in page
        turtle = kb.export(first.id, "turtle")
        prov = kb.export(first.id, "prov-json")
        owl = kb.export(first.id, "owl")
    graph = rdflib.Graph().parse(data=turtle, format="turtle")
    node = rdflib.URIRef(f"urn:tracekb:signature:{signed['tx']}")
    ns = "urn:tracekb:ns#"
    assert str(graph.value(node, rdflib.URIRef(ns + "printedName"))) == "Dr. Ada Auditor"
    assert str(graph.value(node, rdflib.URIRef(ns + "meaning"))) == "reviewed"
    assert graph.value(node, rdflib.URIRef(ns + "signedAt")).toPython().isoformat().startswith(signed["signed"][:19])
    assert graph.value(node, rdflib.URIRef(ns + "signs")) == rdflib.URIRef(first.episode)
    assert len(rdflib.Graph().parse(data=owl, format="xml")) == len(graph)
    doc = json.loads(prov)
    activity = doc["activity"][f"tracekb:signature_{signed['tx']}"]
    assert activity["prov:label"] == signed["text"] and activity["prov:startTime"].startswith(signed["signed"][:19])
    people = [a for a in doc["agent"].values() if a.get("prov:label") == "Dr. Ada Auditor"]
    assert people and "Person" in json.dumps(people[0]["prov:type"])
    # the manifestation is inside the signed content: the exports still verify
    for content in (turtle, prov, owl):
        found = carried(content)
        assert not audit.verify_export(found.bundle, found.format, found.digest, None)


@pytest.mark.parametrize("source", ["--url", "--data"])
def test_the_repl_shows_the_signatures(served, tmp_path: Path, source: str) -> None:
    srv, first, second, auditor, data = served
    env = dict(os.environ, HOME=str(tmp_path), TERM="dumb")
    where = ["--url", srv.url, "--token", auditor] if source == "--url" else ["--data", str(data)]  # read-only beside it
    child = pexpect.spawn(str(TRACEKB), ["repl", *where], env=env, encoding="utf-8", timeout=60, dimensions=(40, 200))
    try:
        child.expect(r"\?- ")
        child.sendline(f":signatures {first.id}")
        child.expect(r"Dr\. Ada Auditor \(ada\), reviewed, " + RFC3339_Z + r"  \(valid; entry \d+\)")
        child.expect(r"\?- ")
        child.sendline(":signatures no-such-episode")
        child.expect("ERROR: existence_error")
        child.sendline(":quit")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)


def test_the_clients_and_the_command_line(served, tmp_path: Path) -> None:
    srv, first, second, auditor, data = served
    env = {**os.environ, "TRACEKB_TOKEN": ADMIN}

    def signers(*args: str, stdin: str = "") -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(TRACEKB), "signers", *args, "--url", srv.url], input=stdin, env=env,
                              capture_output=True, text=True, timeout=120)

    made = signers("create", "fay", "--name", "Fay Final", "--reason", "new QA", stdin="fays password\n")
    assert made.returncode == 0, made.stderr
    assert "fays password" not in made.stdout + made.stderr
    assert {s["signer"]: s["state"] for s in json.loads(signers("list").stdout)}["fay"] == "active"
    assert signers("create", "gus", "--name", "Gus").returncode == 2  # no password on stdin
    assert signers("unlock", "fay", "--reason", "x").returncode == 1  # not locked
    assert [e for e in journal(data) if e[2] == "signer_created" and "'fay'" in e[4] and e[3] == "new QA"]

    async def sign_async() -> dict:
        async with AsyncKBClient(srv.url, auditor, outbox=tmp_path / "async.sqlite") as kb:
            signed = await kb.sign(second.id, "approved", signer="fay", password="fays password")
            assert [s["tx"] for s in (await kb.signatures(second.id))["signatures"]] == [signed["tx"]]
            return signed

    assert asyncio.run(sign_async())["printed_name"] == "Fay Final"
    assert signers("disable", "fay", "--reason", "done").returncode == 0
