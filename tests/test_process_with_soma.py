"""The process scenarios again, with the real SOMA.owl and TraceBotOntology.owl loaded too.

The bundled ontology must merge cleanly with them: the same verdicts, the same rules named.
TraceBotOntology.owl brings its own rules and sample individuals, and these scenarios show
that they do not blur the verdicts: its PostCondition:Grab and Precondition:Grab are refuted
for the insertion skill and the plan steps because the process ontology says they are not
Grabs, and its sample state (`CurrentState has_fluent scn1FrG_Fluent`, a fluent about exactly
one Object, scn1FrG_Canister) is refuted as a fluent about another canister by that
max-cardinality restriction.
"""

from __future__ import annotations

import pytest
from test_process import *  # noqa: F403  (the scenarios, collected again here)
from test_process import ONTOLOGY, RULES, SOMA, TRACEBOT_OWL

from tracekb.kb import KnowledgeBase


@pytest.fixture(scope="module")
def kb():
    if not (SOMA.is_file() and TRACEBOT_OWL.is_file()):
        pytest.skip("SOMA.owl / TraceBotOntology.owl not found under ../shared/ontologies/external")
    with KnowledgeBase(ontologies=[SOMA, TRACEBOT_OWL, ONTOLOGY], rules=[RULES]) as base:
        yield base


def test_the_sample_fluent_is_refuted_by_its_cardinality(kb) -> None:
    kb.tell("has_type(tracebot:soma_Canister, tracebot:'Canister')")
    reply = kb.ask("triple(tracebot:scn1FrG_Fluent, tracebot:about, tracebot:soma_Canister)", explain=True)
    assert reply["truth"] == "false", reply
    assert "max_cardinality(tracebot:scn1FrG_Fluent, tracebot:about, 1)" in str(reply["explanation"])
    assert kb.ask("triple(tracebot:scn1FrG_Fluent, tracebot:about, tracebot:scn1FrG_Canister)")["truth"] == "true"
