"""OWL entailment on real and bundled ontologies: KnowRob's test_owl.owl (owl:AllDisjointClasses,
owl:sameAs) and the TraceBot process rule base with verifications told from their own side.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase

ROOT = Path(__file__).resolve().parents[1]
PROCESS = ROOT / "ontology" / "tracebot-process.ttl"
PROCESS_RULES = ROOT / "rules" / "tracebot-process.swrl"
KNOWROB_TEST = ROOT.parent / "shared" / "ontologies" / "external" / "knowrob-test" / "test_owl.owl"


@pytest.mark.skipif(not KNOWROB_TEST.is_file(), reason=f"{KNOWROB_TEST} not found")
def test_knowrob_test_ontology_all_disjoint_classes_and_same_as() -> None:
    ns = "http://knowrob.org/kb/test_owl#"
    with KnowledgeBase(ontologies=[KNOWROB_TEST]) as kb:
        assert kb.ask(f"disjoint_with('{ns}DisjCls1', '{ns}DisjCls3')")["truth"] == "true"
        kb.tell(f"has_type('{ns}d1', '{ns}DisjCls2')")
        assert kb.ask(f"has_type('{ns}d1', '{ns}DisjCls3')")["truth"] == "false"
        assert kb.ask(f"has_type('{ns}d1', '{ns}DisjCls1')")["truth"] == "false"
        # aIndiv sameAs bIndiv; aIndiv r indiv; bIndiv a B.
        assert kb.ask(f"holds('{ns}bIndiv', '{ns}r', '{ns}indiv')")["truth"] == "true"
        assert kb.ask(f"has_type('{ns}aIndiv', '{ns}B')")["truth"] == "true"


@pytest.mark.parametrize("outcome", ["true", "false", "unknown"])
def test_a_verification_told_only_as_verifies_decides_success(outcome: str) -> None:
    with KnowledgeBase(ontologies=[PROCESS], rules=[PROCESS_RULES]) as kb:
        kb.tell("[has_type(tracebot:inv_open, tracebot:'OpenPack'),"
                " has_type(tracebot:inv_check, tracebot:'VerifyFoilRemoved'),"
                " triple(tracebot:inv_check, tracebot:verifies, tracebot:inv_open),"
                " closed(triple(tracebot:inv_open, tracebot:isVerifiedBy, _))]")
        if outcome != "unknown":
            kb.tell(f"triple(tracebot:inv_check, tracebot:hasVerificationResult, '{outcome}'^^xsd:boolean)")
        reply = kb.ask("is_successful(tracebot:inv_open)", explain=True)
        assert reply["truth"] == outcome, reply
        assert any(item.get("rule") == "Success:OpenPack" for item in reply["explanation"]["because"])
        assert kb.ask("holds(tracebot:inv_open, tracebot:isVerifiedBy, tracebot:inv_check)")["truth"] == "true"
