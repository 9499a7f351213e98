"""The request protocol (kb/engine/protocol.py): one function per dispatcher clause, each request
accepted by Prolog, the tell reply's flags, and no request text built anywhere else."""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import pytest

from tracekb.client.values import IRI
from tracekb.kb import KnowledgeBase
from tracekb.kb.engine import protocol
from tracekb.kb.engine.bridge import PROLOG_DIR, PrologBridge
from tracekb.kb.trail.checkpoints import note_files

ROOT = Path(__file__).resolve().parents[1]
EX = "http://example.org/"
TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
PAYLOADS = {"ask_each_payload", "ask_bound_payload", "replay_payload", "returned_payload"}


def clause_names(file: str, head: str) -> set[str]:
    """The request names of the clauses `head(Name...` in a Prolog file."""
    return set(re.findall(rf"^{head}\(([a-z_]+)", (PROLOG_DIR / file).read_text(), re.MULTILINE))


def test_every_dispatcher_clause_has_one_protocol_function_and_no_more() -> None:
    requests = {name for name, f in inspect.getmembers(protocol, callable)
                if getattr(f, "__module__", None) == protocol.__name__ and not name.startswith("_") and name not in PAYLOADS}
    handled = clause_names("kb_api.pl", "handle") - {"neem"}
    neem = {f"neem_{name}" for name in clause_names("kb_neem.pl", "neem_reply")}
    assert requests == handled | neem
    for name in requests:
        assert getattr(protocol, name).__doc__, f"protocol.{name} has no docstring"


@pytest.fixture
def bridge(kb: KnowledgeBase) -> PrologBridge:
    """The bridge to the store of an in-memory knowledge base (cleared again when it closes)."""
    return PrologBridge()


def accepted(bridge: PrologBridge, request: str, payload: str = "") -> dict:
    reply = bridge.request(request, payload)
    assert isinstance(reply, (dict, list)), (request, reply)
    assert not (isinstance(reply, dict) and "error" in reply), (request, reply)
    return reply


def test_every_protocol_request_is_accepted_by_the_dispatcher(bridge: PrologBridge, tmp_path: Path) -> None:
    digest = "ab" * 32
    assert accepted(bridge, protocol.clear()) == {"cleared": True}
    assert accepted(bridge, protocol.ontology_loaded(digest)) == {"loaded": False}
    load = accepted(bridge, protocol.load(1.0, digest), f"[t('{EX}s', '{EX}p', '{EX}o'), prefix(ex, '{EX}')]")
    assert load["count"] == 3 and accepted(bridge, protocol.ontology_loaded(digest)) == {"loaded": True}
    assert [EX + "s"] in [[iri] for _, iri in accepted(bridge, protocol.local_names())["resources"]]
    told = accepted(bridge, protocol.tell("project", 2.0, 5.0), f"triple('{EX}a', '{EX}p', '{EX}b')")
    assert told["count"] == 1 and told["ends_belief"] is False and told["ended_intervals"] == []
    assert accepted(bridge, protocol.undo(2.0), told["changes"]) == {"undone": True}
    assert accepted(bridge, protocol.replay(), protocol.replay_payload([(3.0, told["changes"])])) == {"replayed": 1}
    untold = accepted(bridge, protocol.tell("unproject", 4.0, 5.0), f"triple('{EX}a', '{EX}p', '{EX}b')")
    assert untold["ends_belief"] is True
    for as_of, truth in ((None, "unknown"), (3.5, "true")):
        answer = accepted(bridge, protocol.ask(10, as_of, as_of, True, 5.0), f"triple('{EX}a', '{EX}p', X)")
        assert answer["truth"] == truth
    each = accepted(bridge, protocol.ask_each([protocol.ask(1, None, None, False, 5.0)] * 2),
                    protocol.ask_each_payload([f"triple('{EX}s', '{EX}p', X)", "nonsense("]))
    assert each[0]["truth"] == "true" and each[1]["error"]["type"] == "syntax_error"
    assert accepted(bridge, protocol.prepare(5.0), f"triple(S, '{EX}p', X)") == {"variables": ["S", "X"]}
    bound = accepted(bridge, protocol.ask_bound(10, None, None, False, 5.0, f"triple(S, '{EX}p', X)"),
                     protocol.ask_bound_payload({"S": IRI(f"{EX}s")}))
    assert bound == {"truth": "true", "solutions": [{"X": {"@id": f"{EX}o"}}]}
    assert accepted(bridge, protocol.statistics())
    snapshot = tmp_path / "store.kbs"
    assert accepted(bridge, protocol.save_snapshot(str(snapshot), 7)) == {"saved": True}
    assert accepted(bridge, protocol.load_snapshot(str(snapshot))) == {"position": 7}
    assert accepted(bridge, protocol.neem_episodes(None)) == {"episodes": []}
    assert accepted(bridge, protocol.neem_exists(TB + "Episode_x", 3.0)) == {"exists": False}
    assert accepted(bridge, protocol.neem_facts(TB + "Episode_x", None))["found"] is False
    assert accepted(bridge, protocol.configure(1 << 30)) == {"configured": True}
    assert accepted(bridge, protocol.shutdown()) == {"stopped": True}
    # the watchdog that shutdown stopped starts again with the next time-limited request
    assert accepted(bridge, protocol.ask(0, None, None, False, 5.0), "true")["truth"] == "true"
    slow = bridge.request(protocol.ask(0, None, None, False, 0.05), "between(1, 5000000, X), X < 0")
    assert slow["error"]["type"] == "time_limit_exceeded", slow  # seconds when not stopped
    for limit, kind in (("0", "domain_error"), ("-1", "domain_error"), ("a", "type_error")):
        refused = bridge.request(protocol.ask(0, None, None, False, 5.0).replace("5.0", limit), "true")
        assert refused["error"]["type"] == kind, (limit, refused)


def test_a_tell_reply_flags_ended_beliefs_and_intervals_and_keeps_the_change_text(kb: KnowledgeBase) -> None:
    bridge = PrologBridge()
    first = accepted(bridge, protocol.tell("project", 10.0, 5.0), f"triple('{EX}a', '{EX}p', \"it's\")")
    assert first["changes"] == f"[add(pos,'{EX}a','{EX}p',\"it's\",0.0,1.0Inf)]", "the journaled text is unchanged"
    assert (first["ends_belief"], first["ended_intervals"]) == (False, [])
    # a quoted `end(` inside a value is text, not a change
    quoted = accepted(bridge, protocol.tell("project", 11.0, 5.0), f"triple('{EX}a', '{EX}q', \"x,end(\")")
    assert quoted["ends_belief"] is False
    ended = accepted(bridge, protocol.tell("project", 12.0, 5.0), f"\\+ triple('{EX}a', '{EX}p', \"it's\")")
    assert ended["ends_belief"] is True and ",end(pos," in ended["changes"]
    begun = accepted(bridge, protocol.tell("project", 13.0, 5.0), f"event_interval('{EX}e', 1, _)")
    assert begun["ended_intervals"] == []
    closed = accepted(bridge, protocol.tell("project", 14.0, 5.0), f"event_interval('{EX}e', _, 2)")
    (interval,) = closed["ended_intervals"]
    assert interval.startswith(TB + "TimeInterval_") and f"'{interval}'" in closed["changes"]
    moved = accepted(bridge, protocol.tell("project", 15.0, 5.0), f"event_interval('{EX}e', _, 3)")
    assert moved["ended_intervals"] == [interval] and moved["ends_belief"] is True


def test_an_episode_end_is_checkpointed_through_the_tell_flag_and_an_action_end_is_not(data_dir: Path) -> None:
    with KnowledgeBase(data_dir=data_dir, checkpoint_every=1000, checkpoint_interval=3600) as kb:
        kb.tell(f"[triple('{TB}ep', rdf:type, soma:'Episode'), event_interval('{TB}ep', 10, _)]")
        kb.tell(f"[triple('{TB}a', rdf:type, dul:'Action'), triple('{TB}ep', dul:hasConstituent, '{TB}a'), "
                f"event_interval('{TB}a', 11, 12)]")
        assert note_files(data_dir / "checkpoints") == [], "an action's end is not an episode's"
        kb.tell(f"event_interval('{TB}ep', _, 30)")
        assert [p.name for p in note_files(data_dir / "checkpoints")] == ["000000000003.note"]


# -- nobody else builds request text ---------------------------------------------------------------

#: Calls that send a request across the bridge: `<receiver>.<method>(request, ...)`.
SENDERS = re.compile(r"(^|\.)(_?bridge|_rt|_?kb|knowledge_base|base)\.(request|read|call)$")


def _built_text(node: ast.expr) -> bool:
    """Whether an expression builds text in place: a literal, an f-string, `+`/`%`, `.format`, `.join`."""
    if isinstance(node, ast.JoinedStr) or isinstance(node, ast.BinOp):
        return True
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return True
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr in {"format", "join"})


def requests_built_outside_protocol(source: str, in_bridge: bool = False) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(source)):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.args):
            continue
        callee = ast.unparse(node.func)
        if SENDERS.search(callee) or (in_bridge and callee == "self.call"):
            if _built_text(node.args[0]):
                found.append(f"line {node.lineno}: {ast.unparse(node)[:100]}")
    return found


def test_the_check_finds_request_text_built_in_place() -> None:
    source = ("self._bridge.request(f'undo({t})', changes)\nkb.read('neem(' + r + ')')\n"
              "self._kb._bridge.request('clear')\nself.call(f'configure({n})', '')\n"
              "self._bridge.request(protocol.clear())\nclient.request('GET', url)\n")
    assert len(requests_built_outside_protocol(source, in_bridge=True)) == 4


def test_no_module_but_protocol_builds_request_text() -> None:
    offenders = {}
    for folder in ("kb", "service", "client"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path == ROOT / "kb" / "engine" / "protocol.py":
                continue
            found = requests_built_outside_protocol(path.read_text(), in_bridge=path.name == "bridge.py")
            if found:
                offenders[str(path.relative_to(ROOT))] = found
    assert not offenders


#: The functors of the requests (kb_api:handle/3) that carry arguments.
FUNCTORS = re.compile(r"(ask|ask_each|tell|load|ontology_loaded|undo|save_snapshot|load_snapshot|neem|configure)\(")


def request_texts(source: str) -> list[str]:
    """The string literals and f-strings (docstrings aside) that begin like a request term,
    such as `f"tell({op}, ..."` kept in a variable before it is sent."""
    tree = ast.parse(source)
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
                  and node.body and isinstance(node.body[0], ast.Expr)}
    parts = {id(part) for node in ast.walk(tree) if isinstance(node, ast.JoinedStr) for part in node.values}
    skipped = docstrings | parts
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr) and node.values and isinstance(node.values[0], ast.Constant):
            text = node.values[0].value
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skipped:
            text = node.value
        else:
            continue
        if FUNCTORS.match(text):
            found.append(f"line {node.lineno}: {text[:60]!r}")
    return found


def test_no_module_but_protocol_holds_request_text() -> None:
    offenders = {}
    for folder in ("kb", "service"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path != ROOT / "kb" / "engine" / "protocol.py":
                found = request_texts(path.read_text())
                if found:
                    offenders[str(path.relative_to(ROOT))] = found
    assert not offenders
