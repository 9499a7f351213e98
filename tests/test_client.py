"""The Python client (`client/`): value encoding, results, retries, the outbox, and traced
actions end to end against a real `tracekb serve` on 127.0.0.1."""

from __future__ import annotations

import asyncio
import datetime
import json
import math
import re
import secrets
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from server import Server

from tracekb.client import (
    IRI,
    AskResult,
    AsyncKBClient,
    KBClient,
    KBError,
    Outbox,
    TellResult,
    Term,
    TypedLiteral,
    Var,
    current_action,
    current_episode,
    from_json,
    neem,
    resource,
    to_text,
    traceable,
    tracebot,
)
from tracekb.client.errors import CONNECTION_ERROR, TIMEOUT
from tracekb.client.retry import OfflineBackoff, RetryPolicy
from tracekb.client.tracing import call_inputs

TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
MINTED = re.compile(re.escape(TB) + r"(\w+)_[0-9a-f]{32}\Z")

NASTY_STRINGS = [
    "", "plain", 'double "quotes"', "single 'quotes'", "back\\slash", "trailing backslash\\",
    "new\nline", "tab\there", "cr\rhere", "nul\x00byte", "bell\x07 del\x7f esc\x1b", "ünïcödé ✓ 😀",
    "0'c", "\\x41\\", "end\\\"", "a %s %d {} }}", "X", "_", "[1, 2]", "foo(bar)", "'quoted atom'",
    "kb_project(halt)", '", halt, "',
]


# -- values: Python to query text ------------------------------------------------------------

@pytest.mark.parametrize(("value", "text"), [
    ("abc", '"abc"'),
    ('a"b', '"a\\"b"'),
    ("a'b", '"a\'b"'),
    ("a\\b", '"a\\\\b"'),
    ("l1\nl2\tx\ry", '"l1\\nl2\\tx\\ry"'),
    ("\x00\x01\x1f\x7f", '"\\x0\\\\x1\\\\x1f\\\\x7f\\"'),
    ("é😀", '"é😀"'),
    (IRI("http://x.org/a#B"), "'http://x.org/a#B'"),
    (IRI("http://x.org/it's"), "'http://x.org/it\\'s'"),
    (True, "'true'^^xsd:boolean"),
    (False, "'false'^^xsd:boolean"),
    (0, "0"), (-3, "-3"), (12345678901234567890, "12345678901234567890"),
    (1.5, "1.5"), (-0.25, "-0.25"), (3.0, "3.0"), (1e-10, "1.0e-10"), (1.5e300, "1.5e+300"),
    (math.inf, "1.0Inf"), (-math.inf, "-1.0Inf"), (math.nan, "1.5NaN"),
    (TypedLiteral("5.1", "http://www.w3.org/2001/XMLSchema#float"), "'5.1'^^'http://www.w3.org/2001/XMLSchema#float'"),
    (TypedLiteral("5", "xsd:int"), "'5'^^xsd:'int'"),
    ([1, "a", [IRI("http://x#y")]], "[1, \"a\", ['http://x#y']]"),
    ((), "[]"),
    (Var("Action"), "Action"),
    (Term("foo(X, [a])"), "foo(X, [a])"),
])
def test_to_text(value: object, text: str) -> None:
    assert to_text(value) == text


def test_to_text_refuses_other_types() -> None:
    for value in (None, {"a": 1}, object(), b"bytes", {1, 2}):
        with pytest.raises(TypeError):
            to_text(value)


def test_var_names_are_checked() -> None:
    for bad in ("x", "1X", "X-Y", "X Y", "", "X)"):
        with pytest.raises(ValueError):
            Var(bad)


def test_floats_read_back_exactly() -> None:
    for value in (0.1, 1 / 3, 2.5e-320, 1.7976931348623157e308, -123456.789e-20):
        assert float(to_text(value)) == value


def test_resource_names() -> None:
    assert resource("canister_1") == f"'{TB}canister_1'"
    assert resource("tracebot:canister_1") == "tracebot:'canister_1'"
    assert resource("soma:Grasping") == "soma:'Grasping'"
    assert resource(tracebot.Grasping) == f"'{TB}Grasping'"
    assert resource("http://example.org/x#it's") == "'http://example.org/x#it\\'s'"
    assert resource("urn:uuid:1234") == "'urn:uuid:1234'"
    assert resource("plain", default_namespace="http://e.org/") == "'http://e.org/plain'"


def test_namespaces() -> None:
    assert tracebot.Grasping == TB + "Grasping"
    assert isinstance(tracebot["has param"], IRI)
    assert tracebot.Grasping in tracebot
    assert IRI(TB + "Grasping").local_name == "Grasping"


def test_from_json_decodes_the_contract_encoding() -> None:
    assert from_json({"@id": "http://x#a"}) == IRI("http://x#a")
    assert isinstance(from_json({"@id": "http://x#a"}), IRI)
    assert from_json({"@value": "INF", "@type": "http://www.w3.org/2001/XMLSchema#double"}) == TypedLiteral(
        "INF", "http://www.w3.org/2001/XMLSchema#double")
    assert from_json({"term": "foo(bar)"}) == Term("foo(bar)")
    assert from_json([1, "s", True, None, 2.5, [{"@id": "i"}]]) == [1, "s", True, None, 2.5, [IRI("i")]]


def test_decoded_values_encode_back() -> None:
    for value in ({"@id": "http://x#a"}, "text", 3, 2.5, True, {"term": "f(x)"},
                  {"@value": "5", "@type": "http://www.w3.org/2001/XMLSchema#int"}):
        assert to_text(from_json(value))  # no TypeError


# -- results, errors, retry policy -----------------------------------------------------------

def test_results_from_json() -> None:
    tell = TellResult.from_json({"ok": True, "tx": 7, "bindings": {"E": {"@id": "http://x#E1"}}})
    assert tell == TellResult(True, 7, {"E": IRI("http://x#E1")})
    ask = AskResult.from_json({"truth": "true", "solutions": [{"X": 1}, {"X": {"@id": "a"}}, {}]})
    assert ask.is_true and not ask.is_false and not ask.is_unknown
    assert ask.values("X") == [1, IRI("a")]
    assert ask.explanation is None
    unknown = AskResult.from_json({"truth": "unknown", "solutions": [], "explanation": {"truth": "unknown"}})
    assert unknown.is_unknown and unknown.explanation == {"truth": "unknown"}
    with pytest.raises(TypeError):
        bool(unknown)


def test_kberror_carries_status_type_message() -> None:
    error = KBError(400, "syntax_error", "operator expected")
    assert (error.status, error.type, error.message) == (400, "syntax_error", "operator expected")
    assert "syntax_error" in str(error) and "400" in str(error)
    assert not error.transient and not error.unreachable
    assert KBError(None, CONNECTION_ERROR, "refused").unreachable
    assert [KBError(s, "t", "m").transient for s in (401, 403, 408, 413, 429, 500, 503)] == [
        True, True, True, False, True, True, True]


def test_kberror_pickles() -> None:
    import pickle

    error = pickle.loads(pickle.dumps(KBError(408, "time_limit_exceeded", "slow")))
    assert (error.status, error.type, error.message) == (408, "time_limit_exceeded", "slow")


def test_retry_policy() -> None:
    policy = RetryPolicy(retries=2, backoff=0.1, max_backoff=0.3)
    down = KBError(None, CONNECTION_ERROR, "x")
    busy = KBError(503, "http_error", "x")
    bad = KBError(400, "syntax_error", "x")
    assert policy.should_retry(0, down, idempotent=False, sent=False)
    assert not policy.should_retry(0, down, idempotent=False, sent=True)
    assert policy.should_retry(1, down, idempotent=True, sent=True)
    slow = KBError(None, TIMEOUT, "x")
    assert policy.should_retry(0, slow, idempotent=False, sent=False)  # connect timeout
    assert not policy.should_retry(0, slow, idempotent=True, sent=True)  # read timeout
    assert not policy.should_retry(2, down, idempotent=True, sent=False)
    assert policy.should_retry(0, busy, idempotent=True, sent=True)
    assert not policy.should_retry(0, busy, idempotent=False, sent=True)
    assert not policy.should_retry(0, bad, idempotent=True, sent=True)
    assert [policy.delay(n) for n in range(4)] == [0.1, 0.2, 0.3, 0.3]


def test_offline_backoff_doubles_and_resets() -> None:
    now = [100.0]
    backoff = OfflineBackoff(first=1.0, maximum=3.0, clock=lambda: now[0])
    assert not backoff.waiting()
    backoff.failed()
    assert backoff.waiting()
    now[0] += 1.01
    assert not backoff.waiting()
    backoff.failed()  # twice as long now
    now[0] += 1.99
    assert backoff.waiting()
    now[0] += 0.02
    assert not backoff.waiting()
    backoff.failed()  # capped at the maximum
    now[0] += 3.01
    assert not backoff.waiting()
    backoff.failed()
    backoff.succeeded()
    assert not backoff.waiting()
    backoff.failed()  # reset to the first delay
    now[0] += 1.01
    assert not backoff.waiting()


# -- the client over a mock transport --------------------------------------------------------

def _mock_client(tmp_path: Path, handler, **kwargs) -> KBClient:
    return KBClient("http://kb.test", "tok", transport=httpx.MockTransport(handler), backoff=0.001,
                    outbox=tmp_path / "outbox.sqlite", **kwargs)


def test_requests_follow_the_contract(tmp_path: Path) -> None:
    seen: list[httpx.Request] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        if request.url.path == "/ask":
            return httpx.Response(200, json={"truth": "false", "solutions": []})
        if request.url.path == "/tokens":
            return httpx.Response(200, json={"token": "t", "name": "n", "role": "auditor"})
        if request.url.path == "/health":
            return httpx.Response(200, json={"status": "ok"})
        return httpx.Response(200, json={"ok": True, "tx": 3, "bindings": {}})

    with _mock_client(tmp_path, handler) as kb:
        assert kb.tell("triple(a, b, c)", reason="why") == TellResult(True, 3, {})
        kb.untell("triple(a, b, c)")
        assert kb.ask("triple(a, b, X)", limit=5, as_of=1700000000.5, explain=True).is_false
        kb.ask("true", as_of="2024-01-01T00:00:00Z")
        assert kb.health() == {"status": "ok"}
        assert kb.create_token("n", "auditor").role == "auditor"
    bodies = [(r.method, r.url.path, json.loads(r.content) if r.content else None) for r in seen]
    assert bodies == [
        ("POST", "/tell", {"query": "triple(a, b, c)", "reason": "why"}),
        ("POST", "/untell", {"query": "triple(a, b, c)"}),
        ("POST", "/ask", {"query": "triple(a, b, X)", "limit": 5, "explain": True, "as_of": 1700000000.5}),
        ("POST", "/ask", {"query": "true", "limit": 100, "explain": False, "as_of": "2024-01-01T00:00:00Z"}),
        ("GET", "/health", None),
        ("POST", "/tokens", {"name": "n", "role": "auditor"}),
    ]
    assert all(r.headers["authorization"] == "Bearer tok" for r in seen)
    assert not (tmp_path / "outbox.sqlite").exists()  # nothing queued, nothing created


def test_idempotent_calls_are_retried_and_tells_are_not(tmp_path: Path) -> None:
    calls: dict[str, int] = {}

    def handler(request: httpx.Request) -> httpx.Response:
        calls[request.url.path] = calls.get(request.url.path, 0) + 1
        if calls[request.url.path] < 3:
            return httpx.Response(503, text="busy")
        if request.url.path == "/ask":
            return httpx.Response(200, json={"truth": "true", "solutions": [{}]})
        return httpx.Response(200, json={"ok": True, "tx": 1, "bindings": {}})

    with _mock_client(tmp_path, handler, retries=2) as kb:
        assert kb.ask("true").is_true
        assert calls["/ask"] == 3
        with pytest.raises(KBError) as caught:
            kb.tell("triple(a, b, c)")
        assert calls["/tell"] == 1
        assert (caught.value.status, caught.value.type, caught.value.message) == (503, "http_error", "busy")


def test_connection_errors_before_sending_are_retried_for_tells(tmp_path: Path) -> None:
    attempts = []

    def handler(request: httpx.Request) -> httpx.Response:
        attempts.append(request.url.path)
        if len(attempts) < 3:
            raise httpx.ConnectError("refused", request=request)
        return httpx.Response(200, json={"ok": True, "tx": 9, "bindings": {}})

    with _mock_client(tmp_path, handler, retries=2) as kb:
        assert kb.tell("triple(a, b, c)").tx == 9
    assert attempts == ["/tell"] * 3

    def read_timeout(request: httpx.Request) -> httpx.Response:
        attempts.append("timeout")
        raise httpx.ReadTimeout("slow", request=request)

    attempts.clear()
    with _mock_client(tmp_path, read_timeout, retries=2) as kb:
        with pytest.raises(KBError) as caught:
            kb.tell("triple(a, b, c)")
        assert caught.value.status is None and caught.value.type == TIMEOUT
        assert attempts == ["timeout"]  # the request may have arrived: not repeated
        with pytest.raises(KBError):
            kb.ask("true")
        assert len(attempts) == 2  # a slow query is not asked again

    def reset_then_ok(request: httpx.Request) -> httpx.Response:
        attempts.append("reset")
        if len(attempts) == 1:
            raise httpx.RemoteProtocolError("Server disconnected without sending a response.", request=request)
        return httpx.Response(200, json={"truth": "true", "solutions": [{}]})

    attempts.clear()
    with _mock_client(tmp_path, reset_then_ok, retries=2) as kb:
        assert kb.ask("true").is_true
        assert attempts == ["reset", "reset"]


def test_error_bodies_are_mapped(tmp_path: Path) -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        if request.url.path == "/ask":
            return httpx.Response(400, json={"error": {"type": "existence_error", "message": "no foo/1"}})
        return httpx.Response(413, text="<html>too large</html>")

    with _mock_client(tmp_path, handler) as kb:
        with pytest.raises(KBError) as caught:
            kb.ask("foo(X)")
        assert (caught.value.status, caught.value.type, caught.value.message) == (400, "existence_error", "no foo/1")
        with pytest.raises(KBError) as caught:
            kb.tell("x")
        assert (caught.value.status, caught.value.type) == (413, "http_error")


# -- the outbox ------------------------------------------------------------------------------

def test_outbox_is_ordered_and_durable(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "outbox.sqlite"
    box = Outbox(path)
    assert box.pending() == 0 and box.peek() == [] and not path.exists()
    seqs = [box.append("tell", f"q{i}", reason=f"r{i}") for i in range(5)]
    box.append("untell", "u")
    box.close()
    assert path.stat().st_mode & 0o777 == 0o600
    box = Outbox(path)
    entries = box.peek()
    assert [e.seq for e in entries[:5]] == seqs
    assert [(e.kind, e.query) for e in entries] == [("tell", f"q{i}") for i in range(5)] + [("untell", "u")]
    assert entries[2].reason == "r2"
    box.remove(seqs[0])
    box.reject(entries[1], KBError(400, "syntax_error", "bad"))
    assert [e.query for e in box.peek()] == ["q2", "q3", "q4", "u"]
    assert box.pending() == 4
    [rejected] = box.rejected()
    assert (rejected.entry.query, rejected.status, rejected.error_type) == ("q1", 400, "syntax_error")
    assert box.peek(limit=2)[-1].query == "q3"
    box.close()


def test_record_queues_when_unreachable_and_rejects_malformed(tmp_path: Path) -> None:
    up = {"value": False}
    delivered: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        if not up["value"]:
            raise httpx.ConnectError("refused", request=request)
        query = json.loads(request.content)["query"]
        if query == "bad":
            return httpx.Response(400, json={"error": {"type": "syntax_error", "message": "no"}})
        delivered.append(query)
        return httpx.Response(200, json={"ok": True, "tx": len(delivered), "bindings": {}})

    with _mock_client(tmp_path, handler, offline_retry=60.0) as kb:
        assert kb.record("q1") is False
        assert kb.record("bad") is False
        assert kb.record("q2") is False
        assert kb.pending() == 3
        with pytest.raises(KBError) as caught:
            kb.tell("direct")  # the outbox goes first; it cannot, so nothing is sent
        assert caught.value.type == CONNECTION_ERROR
        up["value"] = True
        assert kb.record("q3") is False  # still inside the offline window: queued only
        assert delivered == []
        assert kb.flush() == 3
        assert delivered == ["q1", "q2", "q3"]
        assert [r.entry.query for r in kb.outbox.rejected()] == ["bad"]
        assert kb.record("q4") is True
        kb.tell("direct")
        assert delivered == ["q1", "q2", "q3", "q4", "direct"]


# -- neem: the recorded facts ----------------------------------------------------------------

def test_minted_iris() -> None:
    for name, local in ((tracebot.Grasping, "Grasping"), ("soma:Lifting", "Lifting"), ("Action", "Action")):
        iri = neem.mint(name)
        assert isinstance(iri, IRI) and MINTED.match(iri).group(1) == local
    assert neem.mint("Action") != neem.mint("Action")


def test_parameter_literals() -> None:
    assert neem.literal("a\"b") == '"a\\"b"'
    assert neem.literal(3) == "3" and neem.literal(2.5) == "2.5" and neem.literal(True) == "'true'^^xsd:boolean"
    assert neem.literal(IRI("http://x#y")) == "'http://x#y'"
    assert neem.literal({"k": [1, 2]}) == '"{\\"k\\": [1, 2]}"'
    assert neem.literal(None) == '"null"'
    assert neem.literal(object()).startswith('"<object object')
    long = neem.literal("x" * (neem.MAX_TEXT + 50))
    assert len(long) == neem.MAX_TEXT + 2 and long.endswith('…"')
    assert neem.failure_text(ValueError("bad")) == "ValueError: bad"
    assert neem.failure_text(KeyboardInterrupt()) == "KeyboardInterrupt"


def test_call_inputs() -> None:
    class Arm:
        def move(self, pose, *waypoints, speed=1.0, **options):
            pass

    assert call_inputs(Arm().move, ("p",), {}) == [("pose", "p"), ("speed", 1.0)]
    assert call_inputs(Arm.move, (Arm(), "p", "w1", "w2"), {"speed": 2, "mode": "x"}) == [
        ("pose", "p"), ("waypoints[0]", "w1"), ("waypoints[1]", "w2"), ("speed", 2), ("mode", "x")]
    assert call_inputs(lambda obj, force=3.0: None, ("c",), {}) == [("obj", "c"), ("force", 3.0)]
    assert call_inputs(lambda a: None, (1, 2), {}) == [("args[0]", 1), ("args[1]", 2)]  # a bad call


def test_traceable_outside_an_episode_raises() -> None:
    @traceable(task="tracebot:Grasping")
    def grasp() -> None:
        pass

    with pytest.raises(RuntimeError):
        grasp()


# -- against a real server -------------------------------------------------------------------

@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with Server("--memory", admin=secrets.token_urlsafe(24)) as srv:
        yield srv


@pytest.fixture
def kb(server: Server, tmp_path: Path) -> Iterator[KBClient]:
    with KBClient(server.url, server.token, timeout=10.0, outbox=tmp_path / "outbox.sqlite") as client:
        yield client


def _one(result: AskResult) -> dict:
    assert result.is_true, result
    assert len(result.solutions) == 1, result.solutions
    return result.solutions[0]


def test_an_ask_with_bindings_answers_as_the_text_would(kb: KBClient, server: Server) -> None:
    ex = "http://example.org/"
    kb.tell(f"[triple('{ex}c1', '{ex}holds', '{ex}sample'), triple('{ex}c1', '{ex}volume', 5)]")
    query = f"triple(C, '{ex}holds', X)"
    bound = kb.ask(query, bindings={"C": IRI(f"{ex}c1")})
    assert bound.solutions == kb.ask(f"triple('{ex}c1', '{ex}holds', X)").solutions == [{"X": IRI(f"{ex}sample")}]
    assert kb.ask(f"triple(C, '{ex}volume', V)", bindings={"C": IRI(f"{ex}c1"), "V": 5}).is_true
    with pytest.raises(KBError) as refused:
        kb.ask(query, bindings={"C": Term("halt")})
    assert (refused.value.status, refused.value.type) == (400, "type_error")
    with pytest.raises(KBError) as refused:
        kb.ask(query, bindings={"Nope": 1})
    assert (refused.value.status, refused.value.type) == (400, "existence_error")

    async def asynchronously() -> AskResult:
        async with AsyncKBClient(server.url, server.token, outbox=kb.outbox) as client:
            return await client.ask(query, bindings={"C": IRI(f"{ex}c1")})

    assert asyncio.run(asynchronously()).solutions == bound.solutions


def test_tell_ask_round_trip(kb: KBClient) -> None:
    told = kb.tell("kb_project([new_iri(E, soma:'Episode'), is_episode(E)])", reason="test")
    assert told.ok and told.tx > 0
    episode = told.bindings["E"]
    assert isinstance(episode, IRI) and episode.startswith("http")
    assert _one(kb.ask(f"is_episode({to_text(episode)})")) == {}
    assert IRI(episode) in kb.ask("is_episode(E)").values("E")
    kb.tell(f"kb_project(triple({to_text(episode)}, tracebot:hasColor, {to_text('white')}))")
    assert _one(kb.ask(f"triple({to_text(episode)}, tracebot:hasColor, C)")) == {"C": "white"}
    explained = kb.ask(f"triple({to_text(episode)}, tracebot:hasColor, \"white\")", explain=True)
    assert explained.is_true and explained.explanation is not None
    assert kb.ask(f"triple({to_text(episode)}, tracebot:hasColor, C)", as_of=1000.0).is_unknown
    untold = kb.untell(f"triple({to_text(episode)}, tracebot:hasColor, _)")
    assert untold.ok and untold.tx > told.tx
    assert kb.ask(f"triple({to_text(episode)}, tracebot:hasColor, C)").is_unknown
    assert kb.health() == {"status": "ok", "gmp": False}


def test_strings_survive_the_round_trip(kb: KBClient) -> None:
    subject = to_text(neem.mint("Thing"))
    facts = [f"triple({subject}, tracebot:s{i}, {to_text(text)})" for i, text in enumerate(NASTY_STRINGS)]
    kb.tell("kb_project([" + ", ".join(facts) + "])")
    for i, text in enumerate(NASTY_STRINGS):
        assert _one(kb.ask(f"triple({subject}, tracebot:s{i}, V)")) == {"V": text}, repr(text)
        assert _one(kb.ask(f"triple({subject}, tracebot:s{i}, {to_text(text)})")) == {}
    values = [7, -2, 2.5, 1e-10, True, False, IRI("http://example.org/it's#x")]
    kb.tell("kb_project([" + ", ".join(f"triple({subject}, tracebot:v{i}, {to_text(v)})"
                                        for i, v in enumerate(values)) + "])")
    for i, value in enumerate(values):
        assert _one(kb.ask(f"triple({subject}, tracebot:v{i}, V)")) == {"V": value}


def test_errors_are_kberrors(server: Server, kb: KBClient) -> None:
    with pytest.raises(KBError) as caught:
        kb.ask("triple(a, P")
    assert (caught.value.status, caught.value.type) == (400, "syntax_error")
    assert caught.value.message
    with pytest.raises(KBError) as caught:
        kb.tell("kb_project(triple(a, nope:b, c))")
    assert (caught.value.status, caught.value.type) == (400, "existence_error")
    with KBClient(server.url, "not-a-token", outbox=kb.outbox) as stranger:
        with pytest.raises(KBError) as caught:
            stranger.ask("true")
        assert caught.value.status == 401
        assert stranger.health() == {"status": "ok", "gmp": False}
    auditor = kb.create_token("client-test-auditor", "auditor")
    assert (auditor.name, auditor.role) == ("client-test-auditor", "auditor")
    with KBClient(server.url, auditor.token, outbox=kb.outbox) as reader:
        assert reader.ask("true").is_true
        with pytest.raises(KBError) as caught:
            reader.tell("kb_project(triple(a, tracebot:b, c))")
        assert caught.value.status == 403


@pytest.mark.parametrize("as_of", ["2026-12-16T16:50:00", "2026-12-16", "yesterday"])
def test_as_of_without_an_offset_is_refused_as_the_server_refuses_it(server: Server, kb: KBClient, as_of: str) -> None:
    served = httpx.post(server.url + "/ask", json={"query": "true", "as_of": as_of},
                        headers={"Authorization": f"Bearer {server.token}"}).json()["error"]
    with pytest.raises(KBError) as caught:
        kb.ask("true", as_of=as_of)
    assert (caught.value.status, caught.value.type, caught.value.message) == (400, served["type"], served["message"])
    with pytest.raises(KBError) as caught:
        kb.neems(as_of=as_of)
    assert (caught.value.status, caught.value.type) == (400, "domain_error")

    async def ask_async() -> None:
        async with AsyncKBClient(server.url, server.token, outbox=kb.outbox) as client:
            await client.ask("true", as_of=as_of)

    with pytest.raises(KBError) as caught:
        asyncio.run(ask_async())
    assert caught.value.message == served["message"]


def test_a_taken_token_name_is_a_409(kb: KBClient) -> None:
    kb.create_token("client-test-robot", "controller")
    with pytest.raises(KBError) as caught:
        kb.create_token("client-test-robot", "controller")
    assert (caught.value.status, caught.value.type) == (409, "conflict_error") and not caught.value.transient


def test_datetimes_need_a_time_zone(kb: KBClient) -> None:
    with pytest.raises(KBError) as caught:
        kb.ask("true", as_of=datetime.datetime(2026, 12, 16, 16, 50))  # was read in the host's zone
    assert (caught.value.status, caught.value.type) == (400, "domain_error") and "no time zone" in caught.value.message
    berlin = datetime.timezone(datetime.timedelta(hours=1))
    assert kb.ask("true", as_of=datetime.datetime(2026, 12, 16, 17, 50, tzinfo=berlin)).is_true


def test_query_time_limit_is_408(kb: KBClient) -> None:
    with pytest.raises(KBError) as caught:
        kb.ask("between(1, inf, X), X < 0")
    assert caught.value.status == 408 and caught.value.type == "time_limit_exceeded"


def _actions_by_label(kb: KBClient, episode: IRI) -> dict[str, IRI]:
    """Label -> action IRI for every action below `episode` (any depth)."""
    out, todo = {}, [episode]
    while todo:
        parent = todo.pop()
        for s in kb.ask(f"has_subevent({to_text(parent)}, A), triple(A, rdfs:label, L)").solutions:
            assert s["L"] not in out
            out[s["L"]] = s["A"]
            todo.append(s["A"])
    return out


def _parameters(kb: KBClient, action: IRI, direction: str) -> dict[str, object]:
    query = (f"triple({to_text(action)}, tracebot:has{direction}Parameter, P), "
             "triple(P, tracebot:has_param_id, N), triple(P, dul:hasDataValue, V)")
    return {s["N"]: s["V"] for s in kb.ask(query).solutions}


def _children(kb: KBClient, parent: IRI) -> set[IRI]:
    return set(kb.ask(f"has_subevent({to_text(parent)}, A)").values("A"))


def _interval(kb: KBClient, event: IRI) -> tuple[float, float]:
    s = _one(kb.ask(f"event_interval({to_text(event)}, B, E)"))
    return s["B"], s["E"]


def test_traceable_sync_nesting_failure_and_verify(kb: KBClient) -> None:
    before = time.time()
    with kb.episode("sterility-test-sync") as ep:
        assert current_episode() is ep

        @ep.traceable(task=tracebot.Grasping, participants=["canister_1"])
        def grasp(obj: str, force: float = 3.0) -> dict:
            assert current_action() is not None
            lift(obj, height=0.1)
            ep.verify("canister_grasped", True, score=0.97, evidence=["tactile: ok", IRI(TB + "Image_7")],
                      participants=["tracebot:canister_1"])
            return {"grasped": obj}

        @ep.traceable(task="soma:Lifting", participants=["tracebot:canister_1", TB + "gripper"])
        def lift(obj: str, height: float) -> float:
            return height * 2

        @ep.traceable(task="tracebot:Pouring", name="pour-media")
        def pour() -> None:
            raise ValueError("spilled \"media\" 'everywhere'")

        assert grasp("canister_1") == {"grasped": "canister_1"}
        with pytest.raises(ValueError, match="spilled"):
            pour()
        with ep.traceable(task="tracebot:Waiting", parameters={"seconds": 0.01}) as waiting:
            waiting.output("waited", True)
        assert current_action() is None
    assert current_episode() is None
    assert kb.pending() == 0

    actions = _actions_by_label(kb, ep.iri)
    grasp_a, lift_a, pour_a = actions[grasp.__qualname__], actions[lift.__qualname__], actions["pour-media"]
    verify_a, wait_a = actions["canister_grasped"], actions["Waiting"]
    assert _children(kb, ep.iri) == {grasp_a, pour_a, wait_a}
    assert _children(kb, grasp_a) == {lift_a, verify_a}
    assert _one(kb.ask("is_episode(E), triple(E, rdfs:label, \"sterility-test-sync\")")) == {"E": ep.iri}
    for action in (grasp_a, lift_a, verify_a, wait_a):
        assert _one(kb.ask(f"action_succeeded({to_text(action)})")) == {}
    assert _one(kb.ask(f"action_failed({to_text(pour_a)})")) == {}
    assert _one(kb.ask(f"triple({to_text(pour_a)}, tracebot:hasException, X)")) == {
        "X": "ValueError: spilled \"media\" 'everywhere'"}
    assert kb.ask(f"action_succeeded({to_text(pour_a)})").is_unknown
    task = _one(kb.ask(f"executes_task({to_text(grasp_a)}, T), has_type(T, {to_text(tracebot.Grasping)})"))["T"]
    assert MINTED.match(task).group(1) == "Grasping"
    assert _one(kb.ask(f"executes_task({to_text(lift_a)}, T), has_type(T, soma:'Lifting')"))
    assert set(kb.ask(f"has_participant({to_text(lift_a)}, P)").values("P")) == {TB + "canister_1", TB + "gripper"}
    assert kb.ask(f"has_participant({to_text(grasp_a)}, P)").values("P") == [TB + "canister_1"]
    assert _parameters(kb, grasp_a, "Input") == {"obj": "canister_1", "force": 3.0}
    assert _parameters(kb, grasp_a, "Output") == {"return": '{"grasped": "canister_1"}'}
    assert _parameters(kb, lift_a, "Input") == {"obj": "canister_1", "height": 0.1}
    assert _parameters(kb, lift_a, "Output") == {"return": 0.2}
    assert _parameters(kb, wait_a, "Input") == {"seconds": 0.01}
    assert _parameters(kb, wait_a, "Output") == {"waited": True}
    g_begin, g_end = _interval(kb, grasp_a)
    l_begin, l_end = _interval(kb, lift_a)
    e_begin, e_end = _interval(kb, ep.iri)
    assert before <= e_begin <= g_begin <= l_begin <= l_end <= g_end <= e_end <= time.time()
    assert _one(kb.ask(f"has_type({to_text(verify_a)}, tracebot:'Verify')")) == {}
    assert _one(kb.ask(f"triple({to_text(verify_a)}, tracebot:hasVerificationResult, R), "
                       f"triple({to_text(verify_a)}, tracebot:hasVerificationScore, S)")) == {"R": True, "S": 0.97}
    assert set(kb.ask(f"triple({to_text(verify_a)}, tracebot:hasEvidence, X)").values("X")) == {
        "tactile: ok", TB + "Image_7"}


def test_traceable_async_with_async_client(server: Server, tmp_path: Path) -> None:
    async def scenario() -> tuple[IRI, dict[str, IRI]]:
        async with AsyncKBClient(server.url, server.token, outbox=tmp_path / "outbox.sqlite") as kb:
            async with kb.episode("sterility-test-async") as ep:

                @ep.traceable(task=tracebot.Grasping, participants=["canister_2"], name="grasp")
                async def grasp(obj: str) -> str:
                    await asyncio.gather(probe(obj, 1), probe(obj, 2))
                    check(obj)  # a sync traced function inside an async episode
                    await ep.verify("grasp-ok", False, evidence="slipped")
                    return "done"

                @ep.traceable(task="tracebot:Probing", name="probe")
                async def probe(obj: str, n: int) -> int:
                    await asyncio.sleep(0.01)
                    return n

                @ep.traceable(task="tracebot:Checking", name="check")
                def check(obj: str) -> None:
                    pass

                @ep.traceable(task="tracebot:Failing", name="fail")
                async def fail() -> None:
                    raise KeyError("missing")

                assert await grasp("canister_2") == "done"
                with pytest.raises(KeyError):
                    await fail()
                async with ep.traceable(task="tracebot:Waiting", name="wait") as action:
                    action.output("ms", 5)
            assert kb.pending() == 0
            labels = {}
            for s in (await kb.ask(f"has_subevent({to_text(ep.iri)}, A), triple(A, rdfs:label, L)")).solutions:
                labels[s["L"]] = s["A"]
            grasp_a = labels["grasp"]
            children = await kb.ask(f"has_subevent({to_text(grasp_a)}, A), triple(A, rdfs:label, L)")
            assert sorted(s["L"] for s in children.solutions) == ["check", "grasp-ok", "probe", "probe"]
            probes = [s["A"] for s in children.solutions if s["L"] == "probe"]
            for probe_a in probes:
                assert (await kb.ask(f"action_succeeded({to_text(probe_a)})")).is_true
            inputs = {}
            for probe_a in probes:
                solution = (await kb.ask(f"triple({to_text(probe_a)}, tracebot:hasInputParameter, P), "
                                         "triple(P, tracebot:has_param_id, \"n\"), "
                                         "triple(P, dul:hasDataValue, V)")).solutions
                inputs[solution[0]["V"]] = probe_a
            assert set(inputs) == {1, 2}
            assert (await kb.ask(f"action_failed({to_text(labels['fail'])}), "
                                 f"triple({to_text(labels['fail'])}, tracebot:hasException, \"KeyError: 'missing'\")")).is_true
            verify_a = next(s["A"] for s in children.solutions if s["L"] == "grasp-ok")
            result = await kb.ask(f"triple({to_text(verify_a)}, tracebot:hasVerificationResult, R), "
                                  f"triple({to_text(verify_a)}, tracebot:hasEvidence, X)")
            assert result.solutions == [{"R": False, "X": "slipped"}]
            assert (await kb.ask(f"action_succeeded({to_text(labels['wait'])})")).is_true
            return ep.iri, labels

    episode, labels = asyncio.run(scenario())
    assert set(labels) == {"grasp", "fail", "wait"}


def test_module_level_traceable_uses_the_current_episode(kb: KBClient) -> None:
    @traceable(task="tracebot:Screwing", participants=["cap_1"], name="screw")
    def screw(turns: int) -> None:
        pass

    with kb.episode("first") as first:
        screw(2)
    with kb.episode("second") as second:
        with kb.episode("inner") as inner:
            screw(3)
        screw(4)
    for episode, turns in ((first, [2]), (second, [4]), (inner, [3])):
        solutions = kb.ask(f"has_subevent({to_text(episode.iri)}, A), triple(A, rdfs:label, \"screw\"), "
                           "triple(A, tracebot:hasInputParameter, P), triple(P, dul:hasDataValue, T)").solutions
        assert [s["T"] for s in solutions] == turns


def test_async_functions_in_a_sync_episode(kb: KBClient) -> None:
    with kb.episode("sync-episode-async-fn") as ep:

        @ep.traceable(task="tracebot:Moving", name="move")
        async def move(target: str) -> str:
            await asyncio.sleep(0)
            return inner(target)

        @ep.traceable(task="tracebot:Planning", name="plan")
        def inner(target: str) -> str:
            return target.upper()

        assert asyncio.run(move("home")) == "HOME"
    move_a = _one(kb.ask(f"has_subevent({to_text(ep.iri)}, A), triple(A, rdfs:label, \"move\")"))["A"]
    plan_a = _one(kb.ask(f"has_subevent({to_text(move_a)}, A), triple(A, rdfs:label, \"plan\")"))["A"]
    assert kb.ask(f"action_succeeded({to_text(plan_a)}), action_succeeded({to_text(move_a)})").is_true


def test_a_hung_kb_costs_at_most_one_timeout(tmp_path: Path) -> None:
    """A KB that accepts connections but never answers: the robot waits one timeout, then queues.

    The timeout is long next to what queueing costs even on a loaded machine, so waiting
    for a second timeout, or for one in a traced call, cannot pass for overhead."""
    timeout = 3.0
    with socket.socket() as sink:
        sink.bind(("127.0.0.1", 0))
        sink.listen(64)
        url = "http://127.0.0.1:%d" % sink.getsockname()[1]
        began = time.monotonic()
        with KBClient(url, "tok", timeout=timeout, outbox=tmp_path / "outbox.sqlite", offline_retry=30) as kb:
            durations = []
            with kb.episode("hung") as ep:
                @ep.traceable(task="tracebot:Grasping")
                def grasp() -> int:
                    return 1

                for _ in range(3):
                    start = time.monotonic()
                    grasp()
                    durations.append(time.monotonic() - start)
            assert sum(durations) < timeout, durations
            assert time.monotonic() - began < 2 * timeout  # one timeout (the episode's start), then queued
            assert kb.pending() == 1 + 3 * 2 + 1  # episode start, 3 x (start, end), episode end


class RecordingTransport(httpx.BaseTransport):
    """A real HTTP transport that remembers every tell it delivered and the tx it got back."""

    def __init__(self) -> None:
        self.inner = httpx.HTTPTransport()
        self.delivered: list[tuple[str, int]] = []
        self.lock = threading.Lock()

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        response = self.inner.handle_request(request)
        if request.url.path in ("/tell", "/untell"):
            response.read()
            if response.status_code == 200:
                with self.lock:
                    self.delivered.append((json.loads(request.content)["query"], response.json()["tx"]))
        return response

    def close(self) -> None:
        self.inner.close()


def test_no_data_loss_when_the_kb_goes_away(tmp_path: Path) -> None:
    server = Server("--data", str(tmp_path / "data"), admin=secrets.token_urlsafe(24)).start()
    transport = RecordingTransport()
    timeout = 5.0  # long next to a refused connection, even on a loaded machine
    try:
        with KBClient(server.url, server.token, timeout=timeout, outbox=tmp_path / "outbox.sqlite",
                      transport=transport) as kb:
            with kb.episode("sterility-test-offline") as ep:

                @ep.traceable(task=tracebot.Grasping, participants=["canister_3"])
                def step(n: int) -> int:
                    return n * 10

                @ep.traceable(task="tracebot:Assembling", name="assemble")
                def assemble() -> str:
                    step(1)
                    server.stop()  # mid-episode, mid-action
                    online.extend(transport.delivered)
                    durations = []
                    for n in range(2, 6):
                        start = time.monotonic()
                        step(n)
                        durations.append(time.monotonic() - start)
                    start = time.monotonic()
                    ep.verify("assembled", True, score=0.5)
                    durations.append(time.monotonic() - start)
                    assert max(durations) < timeout, durations
                    with pytest.raises(ZeroDivisionError):
                        failing()
                    return "ok"

                @ep.traceable(task="tracebot:Failing", name="failing")
                def failing() -> None:
                    1 / 0

                online: list[tuple[str, int]] = []
                step(0)
                assert assemble() == "ok"
                step(6)
            queued = [entry.query for entry in kb.outbox.peek(limit=1000)]
            # steps 2-5, verify, failing, assemble's end, step 6, the episode's end
            assert transport.delivered == online and len(queued) == 4 * 2 + 1 + 2 + 1 + 2 + 1
            with pytest.raises(KBError) as caught:
                kb.flush()
            assert caught.value.unreachable and kb.pending() == len(queued)

            server.start()  # same port, same data directory
            assert kb.flush() == len(queued)
            assert kb.pending() == 0 and kb.outbox.rejected() == []
            replayed = transport.delivered[len(online):]
            assert [query for query, _ in replayed] == queued  # in order, each once
            txs = [tx for _, tx in transport.delivered]
            assert txs == sorted(txs) and len(set(txs)) == len(txs)

            # everything is in the KB, including what was told before the restart
            steps = {}
            for s in kb.ask(f"triple(A, rdfs:label, \"{step.__qualname__}\"), "
                            "triple(A, tracebot:hasInputParameter, P), triple(P, dul:hasDataValue, N)").solutions:
                steps[s["N"]] = s["A"]
            assert sorted(steps) == list(range(7))
            assemble_a = _one(kb.ask("triple(A, rdfs:label, \"assemble\")"))["A"]
            failing_a = _one(kb.ask("triple(A, rdfs:label, \"failing\")"))["A"]
            verify_a = _one(kb.ask("triple(A, rdfs:label, \"assembled\")"))["A"]
            assert _children(kb, ep.iri) == {steps[0], assemble_a, steps[6]}
            assert _children(kb, assemble_a) == {steps[n] for n in range(1, 6)} | {failing_a, verify_a}
            for n, action in steps.items():
                assert kb.ask(f"action_succeeded({to_text(action)})").is_true, n
                assert _parameters(kb, action, "Output") == {"return": n * 10}
            assert kb.ask(f"action_succeeded({to_text(assemble_a)})").is_true
            assert kb.ask(f"action_failed({to_text(failing_a)})").is_true
            begins = [_interval(kb, steps[n])[0] for n in range(7)]
            assert begins == sorted(begins)
            e_begin, e_end = _interval(kb, ep.iri)
            assert e_begin <= begins[0] and begins[-1] <= e_end
    finally:
        server.stop()
