"""Prepared asks and bound values (`KnowledgeBase.prepare`, `ask(..., bindings=)`), and the memo
of compiled query texts (kb/prolog/kb_prepared.pl): the same answers as the query with the
values in its text, no value that becomes query text, the limits on every path, and a memo that
a change of prefixes invalidates."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tracekb.client.values import IRI, Term, TypedLiteral, Var, to_text
from tracekb.kb import Ask, KnowledgeBase, QueryError

EX = "http://example.org/"
INJECTION = "x), halt, (y"


@pytest.fixture
def facts(kb: KnowledgeBase) -> KnowledgeBase:
    kb.tell(f"[triple('{EX}s1', '{EX}p', '{EX}o1'), triple('{EX}s1', '{EX}p', '{EX}o2'), "
            f"triple('{EX}s1', '{EX}label', \"{INJECTION}\"), triple('{EX}s1', '{EX}size', 5)]")
    kb.tell(f"\\+ triple('{EX}s2', '{EX}p', '{EX}o1')")
    return kb


def plain(kb: KnowledgeBase, query: str, bindings: dict, **options) -> dict:
    """The ask of `query` with the values written into its text, the bound variables left out."""
    for name, value in bindings.items():
        query = query.replace(name, to_text(value))
    return kb.ask(query, **options)


def without_times(answer: dict) -> dict:
    """The answer with the belief times of its explanation dropped (two tells, two times)."""
    if "explanation" in answer:
        items = [{k: v for k, v in item.items() if k != "believed_since"} for item in answer["explanation"]["because"]]
        answer = {**answer, "explanation": {**answer["explanation"], "because": items}}
    return answer


@pytest.mark.parametrize("bindings, truth", [
    ({"S": IRI(f"{EX}s1"), "O": IRI(f"{EX}o1")}, "true"),
    ({"S": IRI(f"{EX}s2"), "O": IRI(f"{EX}o1")}, "false"),
    ({"S": IRI(f"{EX}s3"), "O": IRI(f"{EX}o1")}, "unknown"),
    ({"S": IRI(f"{EX}s1")}, "true"),
])
def test_a_prepared_ask_answers_as_the_query_with_its_values_in_the_text(facts: KnowledgeBase, bindings: dict,
                                                                          truth: str) -> None:
    prepared = facts.prepare(f"triple(S, '{EX}p', O)")
    assert prepared.variables == ("S", "O")
    for options in ({}, {"explain": True}, {"explain": "all"}, {"limit": 1}, {"limit": 0}):
        answer = prepared.ask(bindings, **options)
        assert answer["truth"] == truth
        assert without_times(answer) == without_times(plain(facts, f"triple(S, '{EX}p', O)", bindings, **options))


def test_solutions_name_only_the_variables_left_unbound(facts: KnowledgeBase) -> None:
    answer = facts.prepare(f"triple(S, '{EX}p', O)").ask({"S": IRI(f"{EX}s1")})
    assert answer["solutions"] == [{"O": {"@id": f"{EX}o1"}}, {"O": {"@id": f"{EX}o2"}}]
    assert facts.prepare(f"triple(S, '{EX}p', O)").ask()["solutions"][0] == \
        {"S": {"@id": f"{EX}s1"}, "O": {"@id": f"{EX}o1"}}


def test_a_prepared_ask_as_of_a_time_sees_the_store_of_that_time(kb: KnowledgeBase) -> None:
    kb.tell(f"triple('{EX}a', '{EX}p', '{EX}b')")
    before = time.time()
    time.sleep(0.01)
    kb.untell(f"triple('{EX}a', '{EX}p', '{EX}b')")
    prepared = kb.prepare(f"triple(S, '{EX}p', O)")
    now = prepared.ask({"S": IRI(f"{EX}a")})
    then = prepared.ask({"S": IRI(f"{EX}a")}, as_of=before)
    assert (now["truth"], then["truth"]) == ("unknown", "true")
    assert then == kb.ask(f"triple('{EX}a', '{EX}p', O)", as_of=before)


def test_values_of_every_kind_bind_as_written_in_the_text(facts: KnowledgeBase) -> None:
    prepared = facts.prepare("triple(S, P, O)")
    for value in (f"{INJECTION}", f"{INJECTION}\x1f'\x1f", 5, 5.0, True, TypedLiteral("5", "xsd:integer")):
        bindings = {"S": IRI(f"{EX}s1"), "O": value}
        assert prepared.ask(bindings) == plain(facts, "triple(S, P, O)", bindings)
    assert prepared.ask({"S": IRI(f"{EX}s1"), "O": 5})["solutions"] == [{"P": {"@id": f"{EX}size"}}]
    assert facts.prepare("X = Y").ask({"X": [1, "a", IRI(f"{EX}b")]})["solutions"] == \
        [{"Y": [1, "a", {"@id": f"{EX}b"}]}]


def test_a_value_cannot_inject_query_text(facts: KnowledgeBase) -> None:
    # spliced into the text, the value would end the call and run halt
    label = facts.prepare(f"triple(S, '{EX}label', L)").ask({"S": IRI(f"{EX}s1"), "L": INJECTION})
    assert label == {"truth": "true", "solutions": [{}]}
    as_iri = facts.prepare(f"triple(S, '{EX}p', O)").ask({"S": IRI(INJECTION)})
    assert as_iri == {"truth": "unknown", "solutions": []}
    # a value in a goal's place is a value, not a goal
    with pytest.raises(QueryError) as refused:
        facts.prepare("call(G)").ask({"G": IRI("halt")})
    assert refused.value.type == "existence_error" and "halt/0" in refused.value.message
    for value in (Term("halt"), Var("X"), object(), {"a": 1}):
        with pytest.raises(QueryError) as refused:
            facts.prepare("triple(S, P, O)").ask({"S": value})
        assert refused.value.type == "type_error"
    for text in ("a\x00b", "a\ud800b"):  # text Prolog's C interface cannot take
        with pytest.raises(QueryError) as refused:
            facts.prepare("triple(S, P, O)").ask({"O": text})
        assert refused.value.type == "syntax_error"
    assert facts.ask("true")["truth"] == "true"  # the engine is still there


def test_bindings_name_variables_of_the_query(facts: KnowledgeBase) -> None:
    prepared = facts.prepare("triple(S, P, O)")
    with pytest.raises(QueryError) as refused:
        prepared.ask({"Q": 1})
    assert refused.value.type == "existence_error" and "no variable Q" in refused.value.message
    for name in ("s", "X), halt, (Y", ""):  # a name is never read: only a variable's name binds
        with pytest.raises(QueryError) as refused:
            prepared.ask({name: 1})
        assert refused.value.type == "existence_error"
    with pytest.raises(QueryError) as refused:
        prepared.ask({"S\x1fi": 1})
    assert refused.value.type == "domain_error"
    with pytest.raises(QueryError) as refused:
        facts.ask("triple(S, P, O)", bindings=[("S", 1)])  # type: ignore[arg-type]
    assert refused.value.type == "type_error"


def test_prepare_raises_the_query_error_at_once(kb: KnowledgeBase) -> None:
    for query, error in (("triple(S, P", "syntax_error"), ("shell(ls)", "existence_error"),
                         ("triple(nope:a, P, O)", "existence_error"), ("a\x00b", "syntax_error")):
        with pytest.raises(QueryError) as refused:
            kb.prepare(query)
        assert refused.value.type == error


def test_limits_hold_for_bound_asks(kb: KnowledgeBase) -> None:
    kb.time_limit = 0.2
    start = time.monotonic()
    with pytest.raises(QueryError) as refused:
        kb.prepare("between(1, inf, X), X < L").ask({"L": 0})
    assert refused.value.type == "time_limit_exceeded" and time.monotonic() - start < 60
    kb.max_answer_bytes = 1000
    with pytest.raises(QueryError) as refused:
        kb.prepare("numlist(1, N, L)").ask({"N": 5000})
    assert refused.value.type == "resource_error"
    results = kb.ask_each([Ask("between(1, inf, X), X < L", bindings={"L": 0}),
                           Ask("X = L", bindings={"L": 1}), Ask("X = L", bindings={"Q": 1})])
    assert [r.type if isinstance(r, QueryError) else r["solutions"] for r in results] == \
        ["time_limit_exceeded", [{"X": 1}], "existence_error"]


def test_a_memoised_text_is_compiled_anew_under_other_prefixes(tmp_path: Path) -> None:
    ontology = tmp_path / "ex.ttl"
    ontology.write_text(f"@prefix ex: <{EX}> .\nex:a ex:b ex:c .\n")
    query = "triple(ex:a, ex:b, X)"
    with KnowledgeBase(ontologies=[ontology]) as first:
        assert first.ask(query)["solutions"] == [{"X": {"@id": f"{EX}c"}}]
        assert first.prepare(query).ask()["truth"] == "true"
    with KnowledgeBase() as second:  # no prefix ex: the memo of the first must not answer
        for ask in (lambda: second.ask(query), lambda: second.prepare(query)):
            with pytest.raises(QueryError) as refused:
                ask()
            assert refused.value.type == "existence_error" and "ex" in refused.value.message
        second.load_ontology(ontology)
        assert second.ask(query)["truth"] == "true"


def test_a_prepared_ask_of_a_closed_knowledge_base_is_refused(tmp_path: Path) -> None:
    kb = KnowledgeBase()
    prepared = kb.prepare("true")
    kb.close()
    with pytest.raises(QueryError) as refused:
        prepared.ask()
    assert refused.value.type == "permission_error"
