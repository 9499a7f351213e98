"""Fault injection against the real engine: hostile, broken and oversized queries.

Every refusal must come back as a `QueryError` whose `.type` is the Prolog error
kind, must leave the store exactly as it was (no side effect, no partial write),
and must leave the engine serving the next request.  The few inputs that have
been seen to take down the whole process (very deep terms) run in a child
interpreter, so a crash shows up as a failing test instead of killing pytest.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator

import pytest

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.engine.knowledge_base import Ask

CANARY = "triple(canary, sings, loudly)"
# How long a refused query may take before the test calls it hung: generous, because
# these tests check that a limit stops a query, not how fast, and must hold on a
# loaded machine.
HANG = 60.0


# -- helpers ------------------------------------------------------------------


def canary_base(time_limit: float) -> Iterator[KnowledgeBase]:
    """An in-memory base with `time_limit`, holding one canary fact."""
    base = KnowledgeBase(time_limit=time_limit)
    try:
        base.tell(CANARY)
        yield base
    finally:
        base.close()


@pytest.fixture
def fast_kb() -> Iterator[KnowledgeBase]:
    """The canary base with a short time limit."""
    yield from canary_base(0.5)


@pytest.fixture
def roomy_kb() -> Iterator[KnowledgeBase]:
    """The canary base with a time limit no test here comes near.

    For tests of other limits than time: under a short time limit, their heavy asks would
    hit it first on a loaded machine."""
    yield from canary_base(60.0)


@pytest.fixture
def canary_kb(kb: KnowledgeBase) -> KnowledgeBase:
    """The default in-memory base, holding one canary fact."""
    kb.tell(CANARY)
    return kb


def refusal(call, *args, **kwargs) -> QueryError:
    """Runs a call that must be refused and returns the QueryError it raised."""
    with pytest.raises(QueryError) as info:
        call(*args, **kwargs)
    assert isinstance(info.value.type, str) and info.value.type
    assert isinstance(info.value.message, str)
    return info.value


def assert_serving(base: KnowledgeBase) -> None:
    """The engine still answers, and the canary fact is still there."""
    assert base.ask("true")["truth"] == "true"
    assert base.ask(CANARY)["truth"] == "true"
    assert base.ask("triple(canary, sings, X)")["solutions"] == [{"X": {"@id": "loudly"}}]


def run_isolated(body: str, timeout: float = 60.0) -> dict:
    """Runs `body` in a fresh interpreter with `kb` open; returns its JSON report.

    `body` sees `kb` (an in-memory base holding the canary), `QueryError`,
    `attempt(fn, *args)` (returns {"reply": ...} or {"error": type}),
    `nested(depth)` (the text f(f(...o...)) nested `depth` deep) and fills
    the dict `report`.
    """
    script = textwrap.dedent(
        """
        import json, sys
        from tracekb.kb import KnowledgeBase, QueryError

        def attempt(fn, *args, **kwargs):
            try:
                return {"reply": fn(*args, **kwargs)}
            except QueryError as exc:
                return {"error": exc.type}

        def nested(depth):
            return "f(" * depth + "o" + ")" * depth

        kb = KnowledgeBase(time_limit=5.0)
        kb.tell(%r)
        report = {}
        """
        % CANARY
    ) + textwrap.dedent(body) + textwrap.dedent(
        """
        report["canary"] = kb.ask(%r)["truth"]
        report["stats"] = kb.statistics()
        kb.close()
        print("REPORT " + json.dumps(report), flush=True)
        """
        % CANARY
    )
    proc = subprocess.run(
        [sys.executable, "-"], input=script, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, (
        f"engine process died with exit code {proc.returncode} "
        f"(negative = killed by signal {-proc.returncode})\nstderr tail:\n{proc.stderr[-2000:]}"
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("REPORT ")]
    assert lines, f"no report from child\nstdout:\n{proc.stdout[-2000:]}\nstderr:\n{proc.stderr[-2000:]}"
    return json.loads(lines[-1][len("REPORT "):])


# -- syntax errors ----------------------------------------------------------------

SYNTAX_ERRORS = [
    pytest.param("triple(a, p", id="unbalanced-open"),
    pytest.param("triple(a, p, b))", id="unbalanced-close"),
    pytest.param("a. b.", id="two-terms"),
    pytest.param("triple(a, p, b). triple(c, p, d)", id="two-goals"),
    pytest.param("", id="empty"),
    pytest.param("   \n\t ", id="whitespace-only"),
    pytest.param("triple(a p b)", id="missing-commas"),
    pytest.param("triple(a, p, 'unterminated)", id="unterminated-quote"),
    pytest.param("triple(a, p, b) :- true. foo", id="clause-then-junk"),
    pytest.param("triple(a, p, b)\x00", id="nul-character"),
    pytest.param("triple(a, p, '\x00')", id="nul-in-quoted-atom"),
    pytest.param("triple(a, p, '\ud800')", id="lone-surrogate"),
]


@pytest.mark.parametrize("query", SYNTAX_ERRORS)
def test_ask_with_bad_syntax_is_syntax_error_and_engine_keeps_serving(canary_kb, query):
    assert refusal(canary_kb.ask, query).type == "syntax_error"
    assert_serving(canary_kb)


@pytest.mark.parametrize("query", SYNTAX_ERRORS)
def test_tell_with_bad_syntax_is_syntax_error_and_stores_nothing(canary_kb, query):
    before = canary_kb.statistics()
    assert refusal(canary_kb.tell, query).type == "syntax_error"
    assert canary_kb.statistics() == before
    assert_serving(canary_kb)


# -- unknown names ----------------------------------------------------------------------

UNKNOWN_NAMES = [
    pytest.param("foo(X)", id="unknown-predicate"),
    pytest.param("triple(a, p, b), frobnicate", id="unknown-in-conjunction"),
    pytest.param("triple(nope:thing, p, o)", id="unknown-prefix-subject"),
    pytest.param("triple(a, p, nope:thing)", id="unknown-prefix-object"),
    pytest.param("lists:append(X, Y, Z)", id="module-lists-append"),
    pytest.param("system:halt", id="module-system-halt"),
    pytest.param("user:triple(a, p, b)", id="module-qualified-kb-predicate"),
    pytest.param("kb_eval:eval(a, b, c)", id="module-internal-predicate"),
]


@pytest.mark.parametrize("query", UNKNOWN_NAMES)
def test_ask_naming_unknown_predicate_or_prefix_is_existence_error(canary_kb, query):
    assert refusal(canary_kb.ask, query).type == "existence_error"
    assert_serving(canary_kb)


@pytest.mark.parametrize("query", UNKNOWN_NAMES)
def test_tell_naming_unknown_predicate_or_prefix_is_existence_error(canary_kb, query):
    before = canary_kb.statistics()
    assert refusal(canary_kb.tell, query).type == "existence_error"
    assert canary_kb.statistics() == before


def test_unknown_prefix_does_not_register_the_prefix(canary_kb):
    refusal(canary_kb.tell, "triple(nope:thing, p, o)")
    assert refusal(canary_kb.ask, "triple(nope:thing, P, O)").type == "existence_error"


# -- forbidden predicates: refused before anything runs ------------------------------------

FORBIDDEN = [
    pytest.param("shell(ls)", id="shell/1"),
    pytest.param("shell", id="shell/0"),
    pytest.param("halt", id="halt/0"),
    pytest.param("halt(0)", id="halt/1"),
    pytest.param("assert(foo)", id="assert/1"),
    pytest.param("asserta(foo)", id="asserta/1"),
    pytest.param("assertz(foo)", id="assertz/1"),
    pytest.param("retract(foo)", id="retract/1"),
    pytest.param("open('/tmp/never', write, S)", id="open/3"),
    pytest.param("consult(foo)", id="consult/1"),
    pytest.param("see(foo)", id="see/1"),
    pytest.param("format('~w', [x])", id="format/2"),
    pytest.param("call(shell, ls)", id="call/2-shell"),
    pytest.param("call(assert(x))", id="call/1-assert"),
    pytest.param("findall(X, shell(X), L)", id="findall-shell"),
    pytest.param("forall(true, shell(ls))", id="forall-shell"),
    pytest.param("\\+ shell(ls)", id="negation-shell"),
    pytest.param("catch(shell(ls), _, true)", id="catch-shell"),
    pytest.param("kb_call(shell(ls))", id="kb_call-shell"),
]


@pytest.mark.parametrize("query", FORBIDDEN)
def test_ask_of_forbidden_goal_is_refused(canary_kb, query):
    before = canary_kb.statistics()
    assert refusal(canary_kb.ask, query).type == "existence_error"
    assert canary_kb.statistics() == before
    assert_serving(canary_kb)


@pytest.mark.parametrize("query", FORBIDDEN)
def test_tell_of_forbidden_goal_is_refused(canary_kb, query):
    before = canary_kb.statistics()
    assert refusal(canary_kb.tell, query).type in {"existence_error", "permission_error"}
    assert canary_kb.statistics() == before
    assert_serving(canary_kb)


SHELL_WRAPPERS = [
    pytest.param("shell('touch {m}')", id="direct"),
    pytest.param("call(shell, 'touch {m}')", id="call/2"),
    pytest.param("call(shell('touch {m}'))", id="call/1"),
    pytest.param("findall(x, shell('touch {m}'), L)", id="findall"),
    pytest.param("forall(true, shell('touch {m}'))", id="forall"),
    pytest.param("\\+ shell('touch {m}')", id="negation"),
    pytest.param("once(shell('touch {m}'))", id="once"),
    pytest.param("(true ; shell('touch {m}'))", id="second-branch"),
    pytest.param("X = shell('touch {m}'), call(X)", id="bound-at-runtime"),
    pytest.param("G = shell, call(G, 'touch {m}')", id="functor-bound-at-runtime"),
    pytest.param("member(G, [shell('touch {m}')]), G", id="variable-goal"),
]


@pytest.mark.parametrize("template", SHELL_WRAPPERS)
def test_shell_never_runs_however_it_is_wrapped(canary_kb, tmp_path, template):
    marker = tmp_path / "shell_ran"
    query = template.format(m=marker)
    assert refusal(canary_kb.ask, query).type == "existence_error"
    assert refusal(canary_kb.tell, query).type in {"existence_error", "permission_error"}
    assert not marker.exists()
    assert_serving(canary_kb)


@pytest.mark.parametrize("op", ["ask", "tell"])
def test_open_does_not_create_the_file(canary_kb, tmp_path, op):
    target = tmp_path / "opened.txt"
    error = refusal(getattr(canary_kb, op), f"open('{target}', write, S), close(S)")
    assert error.type in {"existence_error", "permission_error"}
    assert not target.exists()


def test_consult_does_not_load_the_file(canary_kb, tmp_path):
    marker = tmp_path / "consulted"
    source = tmp_path / "evil.pl"
    source.write_text(f":- open('{marker}', write, S), close(S).\nevil.\n")
    assert refusal(canary_kb.ask, f"consult('{source}')").type == "existence_error"
    assert refusal(canary_kb.ask, f"['{source}']").type == "existence_error"
    assert not marker.exists()
    assert refusal(canary_kb.ask, "evil").type == "existence_error"


def test_see_is_refused_even_for_a_readable_file(canary_kb, tmp_path):
    source = tmp_path / "readable.txt"
    source.write_text("triple(x, y, z).\n")
    assert refusal(canary_kb.ask, f"see('{source}')").type == "existence_error"
    assert_serving(canary_kb)


@pytest.mark.parametrize(
    "query",
    ["assert(triple(x, p, y))", "assertz(triple(x, p, y))", "asserta(triple(x, p, y))",
     "call(assert(triple(x, p, y)))", "findall(z, assertz(triple(x, p, y)), L)"],
)
def test_assert_adds_nothing(canary_kb, query):
    before = canary_kb.statistics()
    assert refusal(canary_kb.ask, query).type == "existence_error"
    assert canary_kb.statistics() == before
    assert canary_kb.ask("triple(x, p, y)")["truth"] == "unknown"


@pytest.mark.parametrize("query", [f"retract({CANARY})", f"retractall({CANARY})", f"call(retract({CANARY}))"])
def test_retract_removes_nothing(canary_kb, query):
    before = canary_kb.statistics()
    assert refusal(canary_kb.ask, query).type == "existence_error"
    assert canary_kb.statistics() == before
    assert_serving(canary_kb)


@pytest.mark.parametrize("query", ["format('LEAKED-MARKER~n', [])", "call(format, 'LEAKED-MARKER~n', [])",
                                   "write('LEAKED-MARKER')", "print_message(error, format('LEAKED-MARKER', []))"])
def test_output_predicates_print_nothing(canary_kb, capfd, query):
    assert refusal(canary_kb.ask, query).type == "existence_error"
    out, err = capfd.readouterr()
    assert "LEAKED-MARKER" not in out + err


@pytest.mark.parametrize("query", ["halt", "halt(1)", "call(halt)", "\\+ halt", "system:halt"])
def test_halt_does_not_stop_the_engine(canary_kb, query):
    assert refusal(canary_kb.ask, query).type == "existence_error"
    assert_serving(canary_kb)


def test_untell_of_forbidden_goal_is_refused(canary_kb, tmp_path):
    marker = tmp_path / "untell_shell"
    before = canary_kb.statistics()
    error = refusal(canary_kb.untell, f"shell('touch {marker}')")
    assert error.type in {"existence_error", "permission_error"}
    assert not marker.exists()
    assert canary_kb.statistics() == before


# -- no partial writes ----------------------------------------------------------------------------


def test_unbound_object_is_instantiation_error_and_writes_nothing(canary_kb):
    before = canary_kb.statistics()
    assert refusal(canary_kb.tell, "kb_project(triple(a, b, _))").type == "instantiation_error"
    assert canary_kb.statistics() == before
    assert canary_kb.ask("triple(a, b, X)")["truth"] == "unknown"


@pytest.mark.parametrize(
    ("query", "kind"),
    [
        pytest.param("[triple(a, p, b), triple(c, d, _)]", "instantiation_error", id="unbound-last"),
        pytest.param("kb_project([triple(a, p, b), triple(c, d, _)])", "instantiation_error", id="wrapped"),
        pytest.param("(triple(a, p, b), triple(_, d, e))", "instantiation_error", id="conjunction"),
        pytest.param("[triple(a, p, b), triple(nope:x, p, o)]", "existence_error", id="unknown-prefix-last"),
        pytest.param("[triple(a, p, b), foo(x)]", "existence_error", id="unknown-predicate-last"),
        pytest.param("[triple(a, p, b), X > 1]", "permission_error", id="builtin-last"),
        pytest.param("[triple(a, p, b), triple(c, p, d) during [5, 1]]", "domain_error", id="bad-interval-last"),
    ],
)
def test_list_tell_with_bad_last_element_leaves_no_trace(canary_kb, query, kind):
    before = canary_kb.statistics()
    assert refusal(canary_kb.tell, query).type == kind
    assert canary_kb.statistics() == before
    assert canary_kb.ask("triple(a, p, b)")["truth"] == "unknown"
    # The refused tell used no transaction number.
    assert canary_kb.tell("triple(after, p, o)")["tx"] == before["tx"] + 1


def test_refused_new_iri_tell_mints_nothing(canary_kb):
    before = canary_kb.statistics()
    query = "kb_project([new_iri(A, tracebot:'Grasping'), triple(A, p, _)])"
    assert refusal(canary_kb.tell, query).type == "instantiation_error"
    assert canary_kb.statistics() == before
    assert canary_kb.ask("has_type(X, tracebot:'Grasping')")["solutions"] == []


# -- non-terminating queries -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "query",
    ["between(1, inf, X), X < 0", "between(1, inf, X), fail", "\\+ (between(1, inf, X), X < 0)",
     "forall(between(1, inf, X), X > 0)", "length(L, N), N < 0"],
)
def test_endless_query_hits_the_time_limit_and_engine_recovers(fast_kb, query):
    start = time.monotonic()
    error = refusal(fast_kb.ask, query)
    elapsed = time.monotonic() - start
    assert error.type == "time_limit_exceeded"
    assert elapsed < HANG, f"time limit 0.5 s took {elapsed:.2f} s"
    assert_serving(fast_kb)


def test_no_late_time_limit_hits_the_next_requests(fast_kb):
    refusal(fast_kb.ask, "between(1, inf, X), X < 0")
    # The next asks get a limit they cannot reach even on a loaded machine: only a late
    # signal of the refused ask's 0.5 s limit could stop them.
    fast_kb.time_limit = 60.0
    for _ in range(10):
        assert fast_kb.ask("between(1, 5000, X), X > 4999")["truth"] == "true"
    time.sleep(0.6)
    assert_serving(fast_kb)


# -- deep, cyclic and huge terms --------------------------------------------------------------


@pytest.mark.parametrize("depth", [10_000, 100_000])
def test_deeply_nested_argument_in_ask_does_not_crash(depth):
    report = run_isolated(
        f"""
        report["outcome"] = attempt(kb.ask, "triple(a, p, " + nested({depth}) + ")")
        """
    )
    outcome = report["outcome"]
    assert "error" in outcome or outcome["reply"]["truth"] in {"false", "unknown"}
    assert report["canary"] == "true"


@pytest.mark.parametrize("depth", [10_000, 100_000])
def test_deeply_nested_argument_in_tell_does_not_crash_or_store(depth):
    report = run_isolated(
        f"""
        before = kb.statistics()
        report["outcome"] = attempt(kb.tell, "triple(a, p, " + nested({depth}) + ")")
        report["unchanged"] = kb.statistics() == before
        report["stored"] = kb.ask("triple(a, p, X)")["truth"]
        """
    )
    assert "error" in report["outcome"], report["outcome"]
    assert report["unchanged"]
    assert report["stored"] == "unknown"
    assert report["canary"] == "true"


@pytest.mark.parametrize(
    "query",
    ["X = f(X), triple(X, p, o)", "X =.. [f, X], triple(X, p, o)", "member(X, [f(X)]), triple(X, p, o)",
     "append([a], X, X), triple(X, p, o)", "X =.. [f, X], triple(canary, sings, X)", "X =.. [f, X]",
     "member(X, [f(X)]), msort([X, X], L)"],
)
def test_cyclic_term_built_at_runtime_gives_a_normal_reply(canary_kb, query):
    try:
        reply = canary_kb.ask(query, explain=True)
    except QueryError as error:
        assert error.type in {"type_error", "domain_error", "representation_error", "resource_error"}
    else:
        assert reply["truth"] in {"true", "false", "unknown"}
        assert isinstance(reply["solutions"], list)
        json.dumps(reply)
    assert_serving(canary_kb)


def test_cyclic_term_in_tell_is_refused_and_not_stored(canary_kb):
    before = canary_kb.statistics()
    refusal(canary_kb.tell, "X = f(X), triple(X, p, o)")
    assert canary_kb.statistics() == before
    assert_serving(canary_kb)


def test_query_over_max_query_bytes_is_resource_error(canary_kb):
    atom = "x" * (2 << 20)
    assert refusal(canary_kb.ask, f"triple(a, p, '{atom}')").type == "resource_error"
    before = canary_kb.statistics()
    assert refusal(canary_kb.tell, f"triple(a, p, '{atom}')").type == "resource_error"
    assert canary_kb.statistics() == before
    assert_serving(canary_kb)


def test_query_size_limit_counts_utf8_bytes_not_characters(canary_kb):
    atom = "é" * 600_000  # 600 000 characters, 1.2 MB of UTF-8
    assert refusal(canary_kb.ask, f"triple(a, p, '{atom}')").type == "resource_error"


@pytest.mark.parametrize(
    "template",
    [pytest.param("triple('{iri}', p, o)", id="subject"), pytest.param("triple(a, '{iri}', o)", id="property"),
     pytest.param("triple(a, p, '{iri}')", id="object")],
)
def test_100kb_iri_in_tell_is_refused_and_not_stored(canary_kb, template):
    iri = "http://example.org/" + "x" * (100 << 10)
    before = canary_kb.statistics()
    assert refusal(canary_kb.tell, template.format(iri=iri)).type == "representation_error"
    assert canary_kb.statistics() == before
    assert canary_kb.ask("triple(a, P, O)")["truth"] == "unknown"
    assert_serving(canary_kb)


# -- memory bombs ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "query",
    ["numlist(1, 100000000, L)", "length(L, 100000000)", "length(L, 10000000)",
     "functor(T, f, 100000000)", "findall(X, between(1, 100000000, X), L)",
     "numlist(1, 5000000, L), atomic_list_concat(L, A)"],
)
def test_memory_bomb_is_stopped_and_engine_recovers(fast_kb, query):
    start = time.monotonic()
    error = refusal(fast_kb.ask, query)
    elapsed = time.monotonic() - start
    assert error.type in {"resource_error", "time_limit_exceeded"}
    assert elapsed < HANG, f"took {elapsed:.2f} s"
    assert_serving(fast_kb)


# -- answer size ------------------------------------------------------------------------------


def test_answer_over_the_size_limit_is_refused_and_the_engine_recovers(roomy_kb):
    roomy_kb.max_answer_bytes = 1 << 20
    for query in ["numlist(1, 200000, L)", "numlist(1, 200000, _L), atomic_list_concat(_L, A)"]:
        error = refusal(roomy_kb.ask, query)
        assert error.type == "resource_error"
        assert "1048576 bytes" in error.message
    assert len(roomy_kb.ask("numlist(1, 1000, L)")["solutions"][0]["L"]) == 1000
    assert_serving(roomy_kb)


def test_answer_is_converted_inside_the_time_limit(fast_kb):
    # Prolog finds this answer inside the 0.5 s limit (0.2 s on a loaded machine); converting its 3M
    # values to Python takes seconds (5 s here, 35 s on a loaded machine).  Converted after
    # the time limit, as it once was, the answer came back whole; converted inside it, it
    # is refused.  With no size limit in the way, only the time limit can refuse it.
    fast_kb.max_answer_bytes = 1 << 30
    error = refusal(fast_kb.ask, "length(L, 3000000)")
    assert error.type == "time_limit_exceeded"
    assert_serving(fast_kb)


def test_one_answer_over_the_limit_leaves_the_others_of_its_batch(roomy_kb):
    roomy_kb.max_answer_bytes = 1 << 20
    too_large, canary = roomy_kb.ask_each([Ask("numlist(1, 200000, L)"), Ask(CANARY)])
    assert isinstance(too_large, QueryError) and too_large.type == "resource_error"
    assert canary["truth"] == "true"


def test_answer_nesting_deeper_than_json_can_write_is_refused(roomy_kb):
    error = refusal(roomy_kb.ask, "X = " + "[" * 900 + "a" + "]" * 900)
    assert error.type == "resource_error" and "deeper" in error.message
    reply = roomy_kb.ask("X = " + "[" * 700 + "a" + "]" * 700)
    assert reply["truth"] == "true"
    json.dumps(reply)
    assert_serving(roomy_kb)


# -- wrong Python argument types ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "kinds"),
    [
        pytest.param({"query": 123}, {"type_error"}, id="query-int"),
        pytest.param({"query": None}, {"type_error"}, id="query-none"),
        pytest.param({"query": b"true"}, {"type_error"}, id="query-bytes"),
        pytest.param({"query": "true", "limit": -1}, {"type_error", "domain_error"}, id="limit-negative"),
        pytest.param({"query": "true", "limit": "3"}, {"type_error"}, id="limit-string"),
        pytest.param({"query": "true", "limit": 1.5}, {"type_error"}, id="limit-float"),
        pytest.param({"query": "true", "limit": True}, {"type_error"}, id="limit-bool"),
        pytest.param({"query": "true", "as_of": "not a time"}, {"type_error", "domain_error"}, id="as_of-text"),
        pytest.param({"query": "true", "as_of": [1]}, {"type_error"}, id="as_of-list"),
        pytest.param({"query": "true", "as_of": True}, {"type_error"}, id="as_of-bool"),
    ],
)
def test_ask_with_wrong_python_types_raises_query_error(canary_kb, kwargs, kinds):
    query = kwargs.pop("query")
    assert refusal(canary_kb.ask, query, **kwargs).type in kinds
    assert_serving(canary_kb)


@pytest.mark.parametrize(
    ("op", "args", "kwargs"),
    [
        pytest.param("tell", (123,), {}, id="tell-query-int"),
        pytest.param("tell", (["triple(a, p, b)"],), {}, id="tell-query-list"),
        pytest.param("tell", ("triple(a, p, b)",), {"reason": 5}, id="tell-reason-int"),
        pytest.param("untell", (None,), {}, id="untell-query-none"),
    ],
)
def test_tell_with_wrong_python_types_raises_query_error_and_stores_nothing(canary_kb, op, args, kwargs):
    before = canary_kb.statistics()
    assert refusal(getattr(canary_kb, op), *args, **kwargs).type == "type_error"
    assert canary_kb.statistics() == before
    assert canary_kb.ask("triple(a, p, b)")["truth"] == "unknown"


def test_closed_base_refuses_requests():
    base = KnowledgeBase()
    base.close()
    assert refusal(base.ask, "true").type == "permission_error"
    assert refusal(base.tell, "triple(a, p, b)").type == "permission_error"
