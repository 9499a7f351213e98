"""Issue 18, item 1: the token lifecycle (list, expire, revoke, rotate), against a real server,
through HTTP, the Python clients and `tracekb tokens`; and the token store's own contracts."""

from __future__ import annotations

import asyncio
import json
import os
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from server import Server

from tracekb.client import AsyncKBClient, KBClient, KBError
from tracekb.kb.trail import audit
from tracekb.service.auth import ENV_ADMIN_NAME, Refused, TokenStore

TRACEKB = Path(sys.executable).with_name("tracekb")
ADMIN = "lifecycle-admin-secret"
PATIENCE = 120.0  # seconds an expiry may take to be seen; generous, and never waited when it is early


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = Server("--data", str(tmp_path_factory.mktemp("tokens") / "data"), admin=ADMIN).start()
    try:
        yield srv
    finally:
        srv.stop()


def data_of(srv: Server) -> Path:
    return Path(srv.args[srv.args.index("--data") + 1])


def req(srv: Server, method: str, path: str, body: dict | None = None, token: str = ADMIN,
        source: str | None = None) -> httpx.Response:
    """A request, from `source` (an address of 127.0.0.0/8) when given: failed logins are journaled
    once per address and minute, so a test that reads such an entry uses an address of its own."""
    transport = httpx.HTTPTransport(local_address=source) if source else None
    with httpx.Client(transport=transport, timeout=30) as http:
        return http.request(method, srv.url + path, json=body, headers={"Authorization": f"Bearer {token}"})


def create(srv: Server, name: str, role: str = "controller", **extra: object) -> dict:
    reply = req(srv, "POST", "/tokens", {"name": name, "role": role, **extra})
    assert reply.status_code == 200, reply.text
    return reply.json()


def journal(data: Path) -> list[tuple[str, str, str | None, str]]:
    """(actor, op, reason, detail) of every entry."""
    with sqlite3.connect(f"{data.resolve().as_uri()}/journal.sqlite?mode=ro", uri=True) as db:
        return db.execute("SELECT actor, op, reason, query FROM tx ORDER BY seq").fetchall()


def listed(srv: Server) -> dict[str, dict]:
    reply = req(srv, "GET", "/tokens")
    assert reply.status_code == 200, reply.text
    return {t["name"]: t for t in reply.json()["tokens"]}


def refused(reply: httpx.Response, kind: str) -> None:
    assert reply.status_code == 401, reply.text
    assert reply.json()["error"]["type"] == kind, reply.text
    assert reply.headers["www-authenticate"] == "Bearer"


def test_revocation_takes_effect_on_the_next_request(server: Server) -> None:
    robot = create(server, "robot-revoked")["token"]
    assert req(server, "POST", "/ask", {"query": "true"}, robot).status_code == 200
    revoked = req(server, "DELETE", "/tokens/robot-revoked", {"reason": "robot decommissioned"})
    assert revoked.status_code == 200, revoked.text
    assert revoked.json()["name"] == "robot-revoked" and revoked.json()["revoked"].endswith("Z")
    refused(req(server, "POST", "/ask", {"query": "true"}, robot, source="127.0.1.1"), "token_revoked")
    refused(req(server, "GET", "/neems", token=robot), "token_revoked")
    entries = journal(data_of(server))
    assert (ENV_ADMIN_NAME, "token_revoked", "robot decommissioned", "token 'robot-revoked'") in entries
    # The refusal went the bounded way of failed logins, naming the token for detection.
    assert ("anonymous", "auth_failure", None, "POST /ask from 127.0.1.1: token_revoked 'robot-revoked'") in entries
    # Its name stays taken: the journal's entries of the revoked token stay its own.
    assert req(server, "POST", "/tokens", {"name": "robot-revoked", "role": "controller"}).status_code == 409


def test_revocation_errors(server: Server) -> None:
    create(server, "robot-twice")
    assert req(server, "DELETE", "/tokens/robot-twice", {"reason": "first"}).status_code == 200
    for path, body, status, kind in (
            ("/tokens/robot-twice", {"reason": "again"}, 409, "conflict_error"),
            ("/tokens/nobody", {"reason": "x"}, 404, "existence_error"),
            ("/tokens/robot-twice", {}, 400, "instantiation_error"),  # the why is not optional
            ("/tokens/robot-twice", {"reason": ""}, 400, "type_error"),
            (f"/tokens/{ENV_ADMIN_NAME}", {"reason": "x"}, 403, "permission_error")):
        reply = req(server, "DELETE", path, body)
        assert reply.status_code == status and reply.json()["error"]["type"] == kind, (path, reply.text)
    auditor = create(server, "auditor-cannot-revoke", "auditor")["token"]
    assert req(server, "DELETE", "/tokens/robot-twice", {"reason": "x"}, auditor).status_code == 403
    assert req(server, "GET", "/tokens", token=auditor).status_code == 403
    assert req(server, "POST", "/tokens/robot-twice/rotate", {}, auditor).status_code == 403


def test_a_token_expires(server: Server) -> None:
    made = create(server, "robot-expiring", expires_in=1, reason="a one-second visitor")
    assert made["expires"].endswith("Z")
    # No outcome depends on how fast this machine is: poll until refused, however long it takes.
    deadline = time.monotonic() + PATIENCE
    while (reply := req(server, "POST", "/ask", {"query": "true"}, made["token"])).status_code == 200:
        assert time.monotonic() < deadline, "the token did not expire"
        time.sleep(0.2)
    refused(reply, "token_expired")
    assert "robot-expiring" in reply.json()["error"]["message"]
    token = listed(server)["robot-expiring"]
    assert token["state"] == "expired" and token["expires"] == made["expires"]
    created = [e for e in journal(data_of(server)) if e[1] == "token_created" and "robot-expiring" in e[3]]
    assert created == [(ENV_ADMIN_NAME, "token_created", "a one-second visitor",
                        f"token for 'robot-expiring' with role controller, expires {made['expires']}")]


@pytest.mark.parametrize("expires_in", [0, -5, "60", 1.5, 10**12])
def test_a_bad_expiry_is_refused(server: Server, expires_in: object) -> None:
    reply = req(server, "POST", "/tokens", {"name": "robot-bad-expiry", "role": "controller", "expires_in": expires_in})
    assert reply.status_code == 400 and reply.json()["error"]["type"] == "type_error", reply.text
    assert "robot-bad-expiry" not in listed(server)


def test_the_listing_never_shows_a_secret(server: Server) -> None:
    made = [create(server, f"robot-listed-{i}", expires_in=3600)["token"] for i in range(3)]
    assert req(server, "POST", "/ask", {"query": "true"}, made[0]).status_code == 200
    reply = req(server, "GET", "/tokens")
    text = reply.text
    stored = json.loads((data_of(server) / "tokens.json").read_text())
    for secret in (ADMIN, *made):
        assert secret not in text
    for record in stored:
        assert record["sha256"] not in text  # not even the digests
    tokens = {t["name"]: t for t in reply.json()["tokens"]}
    first = tokens["robot-listed-0"]
    assert set(first) == {"name", "role", "state", "created", "expires", "last_used", "revoked", "environment"}
    assert first["role"] == "controller" and first["state"] == "active" and first["revoked"] is None
    assert first["created"] < first["expires"] and first["last_used"] is not None
    assert tokens["robot-listed-1"]["last_used"] is None
    assert tokens[ENV_ADMIN_NAME]["environment"] is True and tokens[ENV_ADMIN_NAME]["role"] == "admin"


def test_rotation_invalidates_the_old_secret_at_once(server: Server) -> None:
    old = create(server, "robot-rotated", "auditor", expires_in=3600)
    assert req(server, "POST", "/ask", {"query": "true"}, old["token"]).status_code == 200
    reply = req(server, "POST", "/tokens/robot-rotated/rotate", {"reason": "secret seen in a log"})
    assert reply.status_code == 200, reply.text
    new = reply.json()
    assert new["name"] == "robot-rotated" and new["role"] == "auditor" and new["token"] != old["token"]
    assert new["expires"] == old["expires"]  # kept unless expires_in is given
    refused(req(server, "POST", "/ask", {"query": "true"}, old["token"], source="127.0.1.2"), "token_rotated")
    assert req(server, "POST", "/ask", {"query": "true"}, new["token"]).status_code == 200
    # Without a body; and a new expiry.
    again = req(server, "POST", "/tokens/robot-rotated/rotate")
    assert again.status_code == 200 and again.json()["expires"] == new["expires"]
    later = req(server, "POST", "/tokens/robot-rotated/rotate", {"expires_in": 7200}).json()
    assert later["expires"] > new["expires"]
    entries = journal(data_of(server))
    assert (ENV_ADMIN_NAME, "token_rotated", "secret seen in a log",
            f"token 'robot-rotated', expires {old['expires']}") in entries
    assert ("anonymous", "auth_failure", None, "POST /ask from 127.0.1.2: token_rotated 'robot-rotated'") in entries
    for path, status, kind in ((f"/tokens/{ENV_ADMIN_NAME}/rotate", 403, "permission_error"),
                               ("/tokens/nobody/rotate", 404, "existence_error")):
        reply = req(server, "POST", path, {})
        assert reply.status_code == status and reply.json()["error"]["type"] == kind, reply.text
    create(server, "robot-gone")
    req(server, "DELETE", "/tokens/robot-gone", {"reason": "gone"})
    reply = req(server, "POST", "/tokens/robot-gone/rotate", {})
    assert reply.status_code == 409 and reply.json()["error"]["type"] == "conflict_error"


def test_a_name_with_a_slash_is_one_path_segment(server: Server) -> None:
    with KBClient(server.url, ADMIN, outbox=data_of(server).parent / "outbox.sqlite") as kb:
        made = kb.create_token("cell 3/robot", "controller")
        rotated = kb.rotate_token("cell 3/robot", reason="test")
        assert rotated.name == "cell 3/robot" and rotated.token != made.token
        kb.revoke_token("cell 3/robot", "test")
        assert {t.name: t.state for t in kb.list_tokens()}["cell 3/robot"] == "revoked"


def test_the_clients(server: Server, tmp_path: Path) -> None:
    with KBClient(server.url, ADMIN, outbox=tmp_path / "sync.sqlite") as kb:
        made = kb.create_token("robot-sync", "controller", expires_in=600, reason="sync client")
        assert made.expires is not None
        rotated = kb.rotate_token("robot-sync", expires_in=1200, reason="sync rotation")
        assert rotated.token != made.token and rotated.expires > made.expires
        info = {t.name: t for t in kb.list_tokens()}["robot-sync"]
        assert info.state == "active" and info.expires == rotated.expires and info.environment is False
        assert kb.revoke_token("robot-sync", "sync revocation").endswith("Z")
        with pytest.raises(KBError) as error:
            kb.revoke_token("robot-sync", "again")
        assert error.value.status == 409 and error.value.type == "conflict_error"
    with KBClient(server.url, made.token, outbox=tmp_path / "robot.sqlite", retries=0) as robot:
        with pytest.raises(KBError) as error:
            robot.ask("true")
        assert error.value.status == 401 and error.value.type == "token_rotated"
    with KBClient(server.url, rotated.token, outbox=tmp_path / "robot.sqlite", retries=0) as robot:
        with pytest.raises(KBError) as error:
            robot.ask("true")
        assert error.value.status == 401 and error.value.type == "token_revoked"

    async def use_async() -> None:
        async with AsyncKBClient(server.url, ADMIN, outbox=tmp_path / "async.sqlite") as kb:
            made = await kb.create_token("robot-async", "auditor", expires_in=600)
            rotated = await kb.rotate_token("robot-async", reason="async rotation")
            assert rotated.role == "auditor" and rotated.expires == made.expires
            assert "robot-async" in {t.name for t in await kb.list_tokens()}
            assert (await kb.revoke_token("robot-async", "async revocation")).endswith("Z")

    asyncio.run(use_async())
    whys = {(op, reason) for _, op, reason, _ in journal(data_of(server))}
    assert {("token_created", "sync client"), ("token_rotated", "sync rotation"), ("token_revoked", "sync revocation"),
            ("token_rotated", "async rotation"), ("token_revoked", "async revocation")} <= whys


def tracekb(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(TRACEKB), *args], capture_output=True, text=True, timeout=120, env=env)


def test_the_command_line(server: Server) -> None:
    where = ("--url", server.url, "--token", ADMIN)
    made = tracekb("tokens", "create", "robot-cli", "--role", "controller", "--expires-in", "600",
                   "--reason", "from the shell", *where)
    assert made.returncode == 0, made.stderr
    secret = made.stdout.strip()
    assert secret.startswith("tkb_") and "\n" not in secret and "robot-cli" in made.stderr
    assert req(server, "POST", "/ask", {"query": "true"}, secret).status_code == 200
    shown = tracekb("tokens", "list", *where)
    assert shown.returncode == 0 and secret not in shown.stdout
    assert {t["name"]: t["state"] for t in json.loads(shown.stdout)}["robot-cli"] == "active"
    rotated = tracekb("tokens", "rotate", "robot-cli", "--reason", "cli rotation", *where)
    assert rotated.returncode == 0, rotated.stderr
    refused(req(server, "POST", "/ask", {"query": "true"}, secret), "token_rotated")
    revoked = tracekb("tokens", "revoke", "robot-cli", "--reason", "cli revocation", *where)
    assert revoked.returncode == 0, revoked.stderr
    refused(req(server, "POST", "/ask", {"query": "true"}, rotated.stdout.strip()), "token_revoked")
    # Bad input: one line and a non-zero exit, never a traceback.
    for args, code in ((("tokens", "revoke", "robot-cli", "--reason", "again", *where), 1),
                       (("tokens", "list", "--url", server.url, "--token", "wrong"), 1),
                       (("tokens", "list", "--url", server.url), 2)):
        env = {k: v for k, v in os.environ.items() if k != "TRACEKB_TOKEN"}
        failed = tracekb(*args, env=env)
        assert failed.returncode == code, (args, failed.stderr)
        assert len(failed.stderr.strip().splitlines()) == 1 and "Traceback" not in failed.stderr, failed.stderr
    assert tracekb("tokens", "revoke", "robot-cli", *where).returncode == 2  # --reason is required


def test_the_lifecycle_survives_a_restart(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = Server("--data", str(data), admin=ADMIN).start()
    try:
        revoked = create(srv, "robot-r")["token"]
        req(srv, "DELETE", "/tokens/robot-r", {"reason": "before the restart"})
        old = create(srv, "robot-o", "auditor", expires_in=86400)
        new = req(srv, "POST", "/tokens/robot-o/rotate", {"reason": "before the restart"}).json()
        expiring = create(srv, "robot-e", expires_in=1)
        assert req(srv, "POST", "/ask", {"query": "true"}, new["token"]).status_code == 200
        before = listed(srv)
        assert before["robot-o"]["last_used"] is not None
    finally:
        srv.stop()
    stored = {r["name"]: r for r in json.loads((data / "tokens.json").read_text())}
    assert stored["robot-o"]["last_used"] is not None  # written at shutdown
    srv = Server("--data", str(data), admin=ADMIN).start()
    try:
        after = listed(srv)
        for name in ("robot-r", "robot-o", "robot-e"):
            assert after[name] == before[name] or name == "robot-e", name
        assert after["robot-r"]["state"] == "revoked" and after["robot-e"]["expires"] == expiring["expires"]
        refused(req(srv, "POST", "/ask", {"query": "true"}, revoked), "token_revoked")
        refused(req(srv, "POST", "/ask", {"query": "true"}, old["token"]), "token_rotated")
        assert req(srv, "POST", "/ask", {"query": "true"}, new["token"]).status_code == 200
        deadline = time.monotonic() + PATIENCE
        while (reply := req(srv, "POST", "/ask", {"query": "true"}, expiring["token"])).status_code == 200:
            assert time.monotonic() < deadline
            time.sleep(0.2)
        refused(reply, "token_expired")
    finally:
        srv.stop()
    ops = [op for _, op, _, _ in journal(data)]
    assert ops.count("token_created") == 3 and ops.count("token_revoked") == 1 and ops.count("token_rotated") == 1
    assert audit.verify_store(data).ok


# -- the store itself, with its clock in the test's hands ---------------------------------------


class Clock:
    def __init__(self) -> None:
        self.now = 1_800_000_000.0

    def __call__(self) -> float:
        return self.now


def test_the_store_expires_and_notes_uses_without_writing(tmp_path: Path) -> None:
    clock = Clock()
    path = tmp_path / "tokens.json"
    store = TokenStore(path, clock=clock)
    secret, expires = store.create("robot", "controller", expires_in=10)
    assert expires == clock.now + 10
    written = path.read_bytes()
    clock.now += 9.5
    assert store.authenticate(secret).name == "robot"
    assert path.read_bytes() == written  # a use is noted in memory only
    assert store.listing()[0]["last_used"] is not None
    store.flush_usage()
    assert json.loads(path.read_text())[0]["last_used"] == clock.now
    clock.now += 0.5
    with pytest.raises(Refused) as refusal:
        store.authenticate(secret)
    assert refusal.value.type == "token_expired" and refusal.value.name == "robot"
    assert TokenStore(path, clock=clock).listing()[0]["state"] == "expired"
    assert store.authenticate("tkb_unknown") is None


def test_tokens_stored_before_issue_18_still_work(tmp_path: Path) -> None:
    path = tmp_path / "tokens.json"
    path.write_text(json.dumps([{"name": "old", "role": "admin",
                                 "sha256": "5e884898da28047151d0e56f8dc6292773603d0d6aabbdd62a11ef721d1542d8"}]))
    store = TokenStore(path)
    assert store.authenticate("password") is not None
    assert store.listing()[0] == {"name": "old", "role": "admin", "state": "active", "created": None,
                                  "expires": None, "last_used": store.listing()[0]["last_used"], "revoked": None,
                                  "environment": False}
    store.rotate("old")
    with pytest.raises(Refused):
        TokenStore(path).authenticate("password")


def test_each_of_many_tokens_authenticates_as_its_own_through_rotations_and_reloads(tmp_path: Path) -> None:
    # Tokens are looked up by their digest (issue 21), not compared one by one: every state of
    # every token still gives its own answer, after changes and after a reload from the file.
    path = tmp_path / "tokens.json"
    store = TokenStore(path)
    secrets_of = {f"robot-{i}": store.create(f"robot-{i}", ("controller", "auditor")[i % 2])[0] for i in range(200)}
    rotated = {name: secrets_of[name] for name in ("robot-3", "robot-150")}
    for name in rotated:
        secrets_of[name] = store.rotate(name)[0]
    store.revoke("robot-7")
    twice = store.rotate("robot-150")[0]  # its first and second secrets are both retired now
    store.flush_usage()
    for current in (store, TokenStore(path)):
        for i, (name, secret) in enumerate(secrets_of.items()):
            if name == "robot-7":
                with pytest.raises(Refused) as revoked:
                    current.authenticate(secret)
                assert revoked.value.type == "token_revoked" and revoked.value.name == name
            elif name != "robot-150":
                who = current.authenticate(secret)
                assert (who.name, who.role) == (name, ("controller", "auditor")[i % 2])
        assert current.authenticate(twice).name == "robot-150"
        for name, old in [*rotated.items(), ("robot-150", secrets_of["robot-150"])]:
            with pytest.raises(Refused) as refused:
                current.authenticate(old)
            assert refused.value.type == "token_rotated" and refused.value.name == name
        assert current.authenticate("tkb_" + "x" * 43) is None
