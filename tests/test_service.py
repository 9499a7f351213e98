"""The HTTP API (shared/spec/HTTP_API.md) against a real uvicorn on 127.0.0.1."""

from __future__ import annotations

import json
import secrets
import sqlite3
import stat
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from server import Server, start

from tracekb.kb.trail import audit


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    srv = start("--memory", "--time-limit", "0.5", "--max-body-bytes", "65536", "--max-answer-bytes", "100000",
                admin=secrets.token_urlsafe(16))
    try:
        yield srv
    finally:
        srv.stop()


def call(srv: Server, path: str, body: dict, token: str | None = None) -> httpx.Response:
    token = srv.admin if token is None else token
    return httpx.post(srv.url + path, json=body, headers={"Authorization": f"Bearer {token}"}, timeout=10)


def test_health_needs_no_token(server: Server) -> None:
    assert httpx.get(server.url + "/health").json() == {"status": "ok", "gmp": False}


def test_tell_ask_untell_round_trip_with_bindings_and_as_of(server: Server) -> None:
    told = call(server, "/tell", {"query": "kb_project([new_iri(A, tracebot:'Grasping'), is_action(A)])"})
    assert told.status_code == 200
    reply = told.json()
    assert reply["ok"] is True and isinstance(reply["tx"], int)
    action = reply["bindings"]["A"]["@id"]
    asked = call(server, "/ask", {"query": f"is_action('{action}')"}).json()
    assert asked == {"truth": "true", "solutions": [{}]}
    before = time.time()
    time.sleep(0.01)
    untold = call(server, "/untell", {"query": f"triple('{action}', rdf:type, _)", "reason": "test"})
    assert untold.status_code == 200
    assert call(server, "/ask", {"query": f"is_action('{action}')"}).json()["truth"] == "unknown"
    past = call(server, "/ask", {"query": f"is_action('{action}')", "as_of": before}).json()
    assert past["truth"] == "true"


def test_ask_reports_unknown_and_explains(server: Server) -> None:
    reply = call(server, "/ask", {"query": "triple(nobody, knows, X)", "explain": True}).json()
    assert reply["truth"] == "unknown" and reply["solutions"] == []
    assert reply["explanation"]["because"] == [{"missing": "triple(nobody, knows, X)"}]


@pytest.mark.parametrize(
    "query, kind",
    [("triple(a, p", "syntax_error"), ("shell(ls)", "existence_error"), ("triple(nope:x, p, o)", "existence_error")],
)
def test_query_errors_are_400_with_the_prolog_error_kind(server: Server, query: str, kind: str) -> None:
    reply = call(server, "/ask", {"query": query})
    assert reply.status_code == 400
    assert reply.json()["error"]["type"] == kind


def test_bindings_bind_values_as_data_and_answer_as_the_text_would(server: Server) -> None:
    ex = "http://example.org/"
    assert call(server, "/tell", {"query": f"[triple('{ex}s', '{ex}p', '{ex}o'), "
                                           f"triple('{ex}s', '{ex}label', \"x), halt, (y\")]"}).status_code == 200
    query = f"triple(S, '{ex}p', O)"
    bound = call(server, "/ask", {"query": query, "bindings": {"S": {"@id": f"{ex}s"}}, "explain": True}).json()
    plain = call(server, "/ask", {"query": f"triple('{ex}s', '{ex}p', O)", "explain": True}).json()
    assert bound["solutions"] == plain["solutions"] == [{"O": {"@id": f"{ex}o"}}]
    assert bound["explanation"] == plain["explanation"]
    label = call(server, "/ask", {"query": f"triple(S, '{ex}label', L)",
                                  "bindings": {"S": {"@id": f"{ex}s"}, "L": "x), halt, (y"}}).json()
    assert label == {"truth": "true", "solutions": [{}]}
    assert call(server, "/ask", {"query": query, "bindings": {"S": {"@id": "x), halt, (y"}}}).json()["truth"] == "unknown"
    assert httpx.get(server.url + "/health").status_code == 200


@pytest.mark.parametrize("bindings, status, kind", [
    ({"Q": 1}, 400, "existence_error"),
    ({"S": {"term": "halt"}}, 400, "type_error"),
    ({"S": None}, 400, "type_error"),
    ({"S": {"nested": 1}}, 400, "type_error"),
    ([["S", 1]], 400, "type_error"),
])
def test_bad_bindings_are_400_with_the_error_type(server: Server, bindings: object, status: int, kind: str) -> None:
    reply = call(server, "/ask", {"query": "triple(S, p, O)", "bindings": bindings})
    assert reply.status_code == status, reply.text
    assert reply.json()["error"]["type"] == kind


def test_a_bound_ask_keeps_the_time_limit(server: Server) -> None:
    reply = call(server, "/ask", {"query": "between(1, inf, X), X < L", "bindings": {"L": 0}})
    assert reply.status_code == 408 and reply.json()["error"]["type"] == "time_limit_exceeded"


def test_failed_tell_is_400_and_changes_nothing(server: Server) -> None:
    reply = call(server, "/tell", {"query": "[triple(partial, p, o), triple(partial, q, _)]"})
    assert reply.status_code == 400 and reply.json()["error"]["type"] == "instantiation_error"
    assert call(server, "/ask", {"query": "triple(partial, p, o)"}).json()["truth"] == "unknown"


def test_time_limit_is_408(server: Server) -> None:
    reply = call(server, "/ask", {"query": "between(1, inf, X), X < 0"})
    assert reply.status_code == 408
    assert reply.json()["error"]["type"] == "time_limit_exceeded"
    assert call(server, "/ask", {"query": "true"}).json()["truth"] == "true"


def test_answers_of_every_kind_of_value_are_written_as_json(server: Server) -> None:
    # orjson writes the replies; an integer beyond 64 bits, which it refuses, is written too.
    big = 2 ** 70
    reply = call(server, "/ask", {"query": f'X = {big}, Y = "é \\u2603", Z = -0.5, W = [1, "a", b]'})
    assert reply.status_code == 200 and reply.headers["content-type"] == "application/json"
    assert reply.json()["solutions"] == [{"X": big, "Y": "é \u2603", "Z": -0.5, "W": [1, "a", {"@id": "b"}]}]


def test_answer_over_max_answer_bytes_is_400_resource_error(server: Server) -> None:
    reply = call(server, "/ask", {"query": "numlist(1, 20000, L)"})
    assert reply.status_code == 400
    assert reply.json()["error"]["type"] == "resource_error"
    assert "100000 bytes" in reply.json()["error"]["message"]
    assert len(call(server, "/ask", {"query": "numlist(1, 1000, L)"}).json()["solutions"][0]["L"]) == 1000


def test_oversized_body_is_413(server: Server) -> None:
    reply = call(server, "/ask", {"query": "atom_length('" + "a" * 70000 + "', N)"})
    assert reply.status_code == 413
    assert reply.json()["error"]["type"] == "resource_error"


def test_ask_checks_size_token_and_body_in_the_order_the_other_routes_do(server: Server) -> None:
    """POST /ask is served ahead of FastAPI's middleware (service/app.py, serve_ask); /tell goes
    through it: the same refusals, bodies and counts.  A declared oversized body is 413 before
    the token is looked at; a streamed one (no length, chunked) is read only once the token is
    accepted, so a bad token is 401 first.  Each is counted under /ask (a declared oversized
    body was counted under "other" before, its route not known yet)."""
    big = b'{"query": "' + b"a" * 70000 + b'"}'

    def streamed() -> Iterator[bytes]:
        for at in range(0, len(big), 8192):
            yield big[at:at + 8192]

    def post(path: str, token: str, content: bytes | Iterator[bytes]) -> httpx.Response:
        return httpx.post(server.url + path, content=content, timeout=10,
                          headers={"Authorization": f"Bearer {token}", "content-type": "application/json"})

    def count(status: int) -> float:
        text = httpx.get(server.url + "/metrics", headers={"Authorization": f"Bearer {server.admin}"}).text
        line = f'tracekb_requests_total{{endpoint="/ask",status="{status}"}} '
        return next((float(l[len(line):]) for l in text.splitlines() if l.startswith(line)), 0.0)

    before = {status: count(status) for status in (401, 413)}
    for path in ("/ask", "/tell"):
        declared = post(path, "not-a-token", big)
        assert declared.status_code == 413
        assert declared.json() == {"error": {"type": "resource_error", "message": "request body exceeds 65536 bytes"}}
        unknown = post(path, "not-a-token", streamed())
        assert unknown.status_code == 401 and unknown.headers["www-authenticate"] == "Bearer"
        grown = post(path, server.admin, streamed())
        assert grown.status_code == 413 and grown.content == declared.content
    assert count(413) == before[413] + 2 and count(401) == before[401] + 1
    ask, tell = post("/ask", "not-a-token", b"{}"), post("/tell", "not-a-token", b"{}")
    assert (ask.status_code, ask.content, ask.headers["content-type"]) == \
           (tell.status_code, tell.content, tell.headers["content-type"])


def test_malformed_bodies_are_400(server: Server) -> None:
    headers = {"Authorization": f"Bearer {server.admin}", "content-type": "application/json"}
    broken = httpx.post(server.url + "/ask", content=b'{"query": 1', headers=headers)
    assert broken.status_code == 400 and broken.json()["error"]["type"] == "syntax_error"
    missing = httpx.post(server.url + "/ask", json={"limit": 3}, headers=headers)
    assert missing.status_code == 400
    wrong = httpx.post(server.url + "/ask", json={"query": "true", "limit": -1}, headers=headers)
    assert wrong.status_code == 400


def test_a_body_of_only_a_query_is_answered_as_the_model_answers_it(server: Server) -> None:
    """A body holding only a `query` string skips the model's validation (service/app.py,
    plain_query); any other body is validated by it: the same replies either way."""
    from tracekb.service.app import plain_query

    assert plain_query(b'{"query": "true"}') == "true"
    assert plain_query(b' {"query":"a", "query": "b"}\n') == "b"  # the last of a repeated key, as pydantic
    for other in (b'{"query": ""}', b'{"query": 5}', b'{"query": null}', b'{"query": "true", "limit": 1}',
                  b'{"Query": "true"}', b'["true"]', b'"true"', b'{"query": "\\ud800"}', b'{"query": "t', b""):
        assert plain_query(other) is None, other
    headers = {"Authorization": f"Bearer {server.admin}", "content-type": "application/json"}

    def ask(raw: bytes) -> httpx.Response:
        return httpx.post(server.url + "/ask", content=raw, headers=headers, timeout=10)

    query = "triple(X, rdf:type, owl:'Class')"
    plain, validated = ask(json.dumps({"query": query}).encode()), ask(json.dumps({"query": query, "limit": 100}).encode())
    assert plain.status_code == validated.status_code == 200 and plain.content == validated.content
    assert plain.headers["content-type"] == validated.headers["content-type"] == "application/json"
    for refused in (b'{"query": ""}', b'{"query": 5}', b'{"query": "true", "extra": 1}', b'["true"]'):
        reply = ask(refused)
        assert reply.status_code == 400 and reply.json()["error"]["type"] == "type_error", refused
    assert ask(b'{"query": "true", "limit": 0}').json() == {"truth": "true", "solutions": []}


def test_missing_or_unknown_token_is_401(server: Server) -> None:
    assert httpx.post(server.url + "/ask", json={"query": "true"}).status_code == 401
    reply = call(server, "/ask", {"query": "true"}, token="not-a-token")
    assert reply.status_code == 401
    assert reply.json()["error"]["type"] == "authentication_error"
    assert httpx.get(server.url + "/openapi.json").status_code == 401


@pytest.mark.parametrize("path", ["/ask", "/tell", "/untell", "/neems"])
def test_authentication_comes_before_body_validation(server: Server, path: str) -> None:
    """A caller without a token learns nothing about the body it sent, and one without the
    role is refused before its body is looked at."""
    assert call(server, path, {}, token="not-a-token").status_code == 401
    auditor = call(server, "/tokens", {"name": f"checker{path[1:]}", "role": "auditor"}).json()["token"]
    if path != "/ask":
        refused = call(server, path, {}, token=auditor)
        assert refused.status_code == 403, refused.json()
    assert call(server, path, {}).status_code == 400


def test_roles(server: Server) -> None:
    auditor = call(server, "/tokens", {"name": "inspector", "role": "auditor"}).json()
    controller = call(server, "/tokens", {"name": "robot", "role": "controller"}).json()
    assert auditor["role"] == "auditor" and auditor["name"] == "inspector" and len(auditor["token"]) >= 40
    assert call(server, "/tell", {"query": "triple(r, p, o)"}, token=controller["token"]).status_code == 200
    assert call(server, "/ask", {"query": "triple(r, p, o)"}, token=auditor["token"]).json()["truth"] == "true"
    refused = call(server, "/tell", {"query": "triple(x, p, o)"}, token=auditor["token"])
    assert refused.status_code == 403 and refused.json()["error"]["type"] == "permission_error"
    assert call(server, "/tokens", {"name": "x", "role": "admin"}, token=controller["token"]).status_code == 403
    assert call(server, "/tokens", {"name": "x", "role": "root"}).status_code == 400


def test_a_method_the_path_does_not_serve_is_405_method_not_allowed(server: Server) -> None:
    reply = httpx.get(server.url + "/ask", headers={"Authorization": f"Bearer {server.admin}"})
    assert reply.status_code == 405 and reply.headers["allow"] == "POST"
    assert reply.json()["error"]["type"] == "method_not_allowed"  # not a role's permission (issue 17)


def test_openapi_schema_describes_the_contract(server: Server) -> None:
    schema = httpx.get(server.url + "/openapi.json", headers={"Authorization": f"Bearer {server.admin}"}).json()
    assert {"/health", "/tell", "/untell", "/ask", "/tokens"} <= set(schema["paths"])
    assert {"400", "401", "403", "408", "413"} <= set(schema["paths"]["/ask"]["post"]["responses"])


def test_generated_admin_token_is_private_and_tokens_are_stored_hashed(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = start("--data", str(data))
    try:
        token_file = data / "admin.token"
        assert stat.S_IMODE(token_file.stat().st_mode) == 0o600
        admin = token_file.read_text().strip()
        created = httpx.post(srv.url + "/tokens", json={"name": "robot", "role": "controller"},
                             headers={"Authorization": f"Bearer {admin}"}).json()["token"]
        httpx.post(srv.url + "/ask", json={"query": "true"}, headers={"Authorization": "Bearer wrong"})
    finally:
        err = srv.stop()
    # Never starting with "-", a token passes as `--token TOKEN` on a command line.
    assert admin.startswith("tkb_") and created.startswith("tkb_")
    stored = (data / "tokens.json").read_text()
    assert admin not in stored and created not in stored
    assert stat.S_IMODE((data / "tokens.json").stat().st_mode) == 0o600
    assert admin not in err and created not in err
    assert str(token_file) in err
    with sqlite3.connect(data / "journal.sqlite") as db:
        ops = [row[0] for row in db.execute("SELECT op FROM tx ORDER BY seq")]
        rows = db.execute("SELECT query FROM tx").fetchall()
    assert "token_created" in ops and "auth_failure" in ops
    assert all(created not in q and admin not in q for (q,) in rows)


def test_tokens_survive_a_restart(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = start("--data", str(data))
    admin = (data / "admin.token").read_text().strip()
    robot = httpx.post(srv.url + "/tokens", json={"name": "robot", "role": "controller"},
                       headers={"Authorization": f"Bearer {admin}"}).json()["token"]
    httpx.post(srv.url + "/tell", json={"query": "triple(kept, p, o)"}, headers={"Authorization": f"Bearer {robot}"})
    srv.stop()
    srv = start("--data", str(data))
    try:
        reply = httpx.post(srv.url + "/ask", json={"query": "triple(kept, p, o)"},
                           headers={"Authorization": f"Bearer {robot}"})
        assert reply.json()["truth"] == "true"
        assert (data / "admin.token").read_text().strip() == admin
    finally:
        srv.stop()


def test_metrics_count_requests_by_endpoint_and_status(server: Server) -> None:
    call(server, "/ask", {"query": "true"})
    call(server, "/ask", {"query": "triple(a, p"})
    headers = {"Authorization": f"Bearer {server.admin}"}
    text = httpx.get(server.url + "/metrics", headers=headers).text
    assert 'tracekb_requests_total{endpoint="/ask",status="200"}' in text
    assert 'tracekb_requests_total{endpoint="/ask",status="400"}' in text
    assert "tracekb_request_seconds_bucket" in text and "tracekb_journal_entries" in text
    assert httpx.get(server.url + "/metrics").status_code == 401


def test_the_bundled_process_ontology_and_rules_are_served(server: Server) -> None:
    reply = call(server, "/ask", {"query": "swrl_rule(L, _, _)", "limit": 1000}).json()
    assert reply["truth"] == "true" and len(reply["solutions"]) > 10
    assert call(server, "/ask", {"query": "is_class(tracebot:'FitCanisterToDrain')"}).json()["truth"] == "true"


# -- issue 13: as_of needs its UTC offset, failed logins are bounded, names are unique ------------


@pytest.mark.parametrize("as_of, problem", [("2026-12-16T16:50:00", "has no UTC offset"),
                                            ("2026-12-16", "is a date, not a time"),
                                            ("yesterday", "neither Unix seconds nor an RFC 3339 time")])
def test_as_of_without_an_offset_is_refused(server: Server, as_of: str, problem: str) -> None:
    # Read in the host's time zone, the same question gave different answers under TZ=UTC and
    # TZ=Europe/Berlin.
    reply = call(server, "/ask", {"query": "true", "as_of": as_of})
    assert reply.status_code == 400, reply.text
    assert reply.json()["error"]["type"] == "domain_error" and problem in reply.json()["error"]["message"]
    listed = httpx.get(server.url + "/neems", params={"as_of": as_of},
                       headers={"Authorization": f"Bearer {server.admin}"})
    assert listed.status_code == 400 and listed.json()["error"]["type"] == "domain_error"
    for fine in ("2026-12-16T16:50:00Z", "2026-12-16T17:50:00+01:00", 1797439800, "1797439800"):
        assert call(server, "/ask", {"query": "true", "as_of": fine}).status_code == 200, fine


def journal(data: Path) -> list[tuple[str, str]]:
    with sqlite3.connect(f"{data.resolve().as_uri()}/journal.sqlite?mode=ro", uri=True) as db:
        return db.execute("SELECT op, query FROM tx ORDER BY seq").fetchall()


def test_anonymous_requests_add_a_bounded_number_of_entries(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = start("--data", str(data), admin="bounded-admin-secret")
    try:
        before = len(journal(data))
        # The first failure opens a window of 60 s, which the 120 requests take a few seconds of.
        with httpx.Client(base_url=srv.url, headers={"Authorization": "Bearer wrong"}) as wrong:
            for _ in range(100):  # one client: a new one each time loads the CA bundle again
                assert wrong.post("/ask", json={"query": "true"}).status_code == 401
        # 20 more sources (all of 127.0.0.0/8 is this host): beyond the first 16 of the window,
        # they are only counted.
        for host in range(2, 22):
            with httpx.Client(transport=httpx.HTTPTransport(local_address=f"127.0.0.{host}")) as other:
                assert other.get(srv.url + "/neems").status_code == 401
        running = journal(data)[before:]
        assert [op for op, _ in running] == ["auth_failure"] * 16  # detected at once, not 120 times
        assert running[0][1] == "POST /ask from 127.0.0.1" and running[1][1] == "GET /neems from 127.0.0.2"
        metrics = httpx.get(srv.url + "/metrics", headers={"Authorization": "Bearer bounded-admin-secret"}).text
        assert "tracekb_auth_failures_total 120.0" in metrics
    finally:
        srv.stop()
    # A clean stop journals the counts of the open window: none is lost.
    ops, details = zip(*journal(data)[before:])
    assert ops == ("auth_failure",) * 16 + ("auth_failure_summary",)
    summary = json.loads(details[-1])
    assert summary["failures"] == 120 and summary["other_sources"] == 5
    assert summary["sources"] == {"127.0.0.1": 100, **{f"127.0.0.{h}": 1 for h in range(2, 17)}}
    assert summary["from"] <= summary["until"]
    assert audit.verify_store(data).ok


def test_token_names_are_unique(server: Server) -> None:
    assert call(server, "/tokens", {"name": "unique-robot", "role": "controller"}).status_code == 200
    for name, role in (("unique-robot", "controller"), ("unique-robot", "auditor"),
                       ("admin (TRACEKB_ADMIN_TOKEN)", "admin")):
        again = call(server, "/tokens", {"name": name, "role": role})
        assert again.status_code == 409, again.text
        assert again.json()["error"]["type"] == "conflict_error" and repr(name) in again.json()["error"]["message"]


def test_a_new_admin_token_gets_a_name_of_its_own(tmp_path: Path) -> None:
    data = tmp_path / "data"
    start("--data", str(data)).stop()
    first = (data / "admin.token").read_text().strip()
    (data / "admin.token").unlink()  # lost: the next start makes another admin token
    srv = start("--data", str(data))
    try:
        second = (data / "admin.token").read_text().strip()
        for token in (first, second):
            assert httpx.post(srv.url + "/ask", json={"query": "true"},
                              headers={"Authorization": f"Bearer {token}"}).status_code == 200
    finally:
        err = srv.stop()
    names = [r["name"] for r in json.loads((data / "tokens.json").read_text())]
    assert names == ["admin", "admin-2"] and "'admin-2'" in err
    created = [q for op, q in journal(data) if op == "token_created"]
    assert created == ["token for 'admin' with role admin", "token for 'admin-2' with role admin"]


def test_the_journal_and_its_side_files_are_private(tmp_path: Path) -> None:
    data = tmp_path / "data"
    srv = start("--data", str(data), admin="private-admin-secret")
    try:
        told = httpx.post(srv.url + "/tell", json={"query": "triple(a, p, b)"},
                          headers={"Authorization": "Bearer private-admin-secret"})
        assert told.status_code == 200
        for name in ("journal.sqlite", "journal.sqlite-wal", "journal.sqlite-shm"):
            assert stat.S_IMODE((data / name).stat().st_mode) == 0o600, name
    finally:
        srv.stop()
    (data / "journal.sqlite").chmod(0o644)  # as an older version made it
    start("--data", str(data), admin="private-admin-secret").stop()
    assert stat.S_IMODE((data / "journal.sqlite").stat().st_mode) == 0o600
