"""The report's section 6.4 dialogue (D4.2, "Interfaces as Formal Query Language"), run as written.

The queries are read out of ../shared/background/D4.2-task-verification.md: every code block of
section 6.4 that is a `kb_project(...)` or `kb_call(...)` is told or asked in order, with its
text unchanged.  The report names the action `tracebot:'GraspingX1GH07'` in the second tell
(the IRI its first tell printed), so that is the action the parameter belongs to.

`has_parameter/2` is `tracebot:has_parameter`, the property TraceBotOntology.owl's rules read, so
a parameter told this way is seen by triple/3, by the rules and by the episode's NEEM.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase

REPORT = Path(__file__).resolve().parents[2] / "shared" / "background" / "D4.2-task-verification.md"
ROOT = Path(__file__).resolve().parents[1]
TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"


def dialogue() -> list[str]:
    """The kb_project / kb_call texts of the report's section 6.4, in order."""
    text = REPORT.read_text(encoding="utf-8")
    section = text[text.index("## 6.4 "):text.index("## 6.5 ")]
    blocks = re.findall(r"```\n(.*?)```", section, flags=re.S)
    return [b.strip() for b in blocks if b.lstrip().startswith(("kb_project(", "kb_call("))]


@pytest.fixture(params=["bare", "process"])
def kb(request):
    if not REPORT.is_file():
        pytest.skip(f"the report {REPORT} not found (../shared beside the checkout)")
    if request.param == "bare":
        base = KnowledgeBase()
    else:  # as `tracekb serve` starts: the process ontology and rule base
        base = KnowledgeBase(ontologies=[ROOT / "ontology" / "tracebot-process.ttl"],
                             rules=[ROOT / "rules" / "tracebot-process.swrl"])
    with base:
        yield base


def test_the_report_dialogue_runs_as_written(kb: KnowledgeBase) -> None:
    queries = dialogue()
    assert [q.split("(", 1)[0] for q in queries] == ["kb_project", "kb_project", "kb_call"], queries
    grasping = kb.tell(queries[0])["bindings"]["Action"]["@id"]
    obj = kb.tell(queries[1])["bindings"]["Object"]["@id"]
    assert grasping.startswith(TB + "Grasping_") and obj.startswith(TB + "Canister_")
    # Nothing says whether the grasp succeeded: undecided, not "no".
    assert kb.ask(queries[2])["truth"] == "unknown"

    action = "tracebot:'GraspingX1GH07'"
    expected = [{"O": {"@id": obj}}]
    assert kb.ask(f"has_parameter({action}, O)")["solutions"] == expected
    assert kb.ask(f"triple({action}, tracebot:has_parameter, O)")["solutions"] == expected
    assert kb.ask(f"holds({action}, tracebot:has_parameter, O)")["solutions"] == expected
    assert kb.ask("has_parameter(A, O)")["solutions"] == [{"A": {"@id": TB + "GraspingX1GH07"}, "O": {"@id": obj}}]
    assert kb.ask(f"is_object('{obj}'), instance_of('{obj}', tracebot:'Canister')")["truth"] == "true"
    assert kb.ask(f"is_action('{grasping}')")["truth"] == "true"


def test_a_neem_holds_the_parameter_and_its_type_but_not_the_rest_of_the_object(kb: KnowledgeBase) -> None:
    from tracekb.kb.neem import episodes

    kb.tell("[has_type(tracebot:ep1, soma:'Episode'), has_subevent(tracebot:ep1, tracebot:grasp1),"
            " is_action(tracebot:grasp1), has_parameter(tracebot:grasp1, tracebot:can1),"
            " has_type(tracebot:can1, tracebot:'Canister'), triple(tracebot:can1, tracebot:hasColor, \"white\")]")
    rows = {(s, p, o["@id"] if isinstance(o, dict) else o) for s, p, o, _, _ in episodes.facts(kb, TB + "ep1").facts}
    assert (TB + "grasp1", TB + "has_parameter", TB + "can1") in rows
    assert (TB + "can1", "http://www.w3.org/1999/02/22-rdf-syntax-ns#type", TB + "Canister") in rows
    assert not any(s == TB + "can1" and p == TB + "hasColor" for s, p, _ in rows)  # world knowledge


TRACEBOT = REPORT.parents[1] / "ontologies" / "external" / "tracebot-naivphys4rp" / "TraceBotOntology.owl"


@pytest.mark.skipif(not TRACEBOT.is_file(), reason=f"{TRACEBOT} not found")
def test_the_ontology_rules_see_a_parameter_told_with_has_parameter() -> None:
    # Figures 6.7-6.10 with the action's parameter told the section 6.4 way.
    from test_rules import CANISTER, FLUENT, STATE

    with KnowledgeBase(ontologies=[TRACEBOT]) as kb:
        for told in (CANISTER, FLUENT, STATE):
            kb.tell(told)
        kb.tell("[has_type(tracebot:scn1FrG_Grab, tracebot:'Grab'),"
                " has_parameter(tracebot:scn1FrG_Grab, tracebot:scn1FrG_Canister)]")
        assert kb.ask("is_feasible(tracebot:scn1FrG_Grab)")["truth"] == "true"
