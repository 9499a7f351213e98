"""The process scenarios again, with the real SOMA.owl and TraceBotOntology.owl loaded too.

The bundled ontology must merge cleanly with them: the same verdicts, the same rules named.
Two scenarios are left to the own-ontology run: TraceBotOntology.owl's PostCondition:Grab
also concludes success for any tracebot:Grab, and a grasp step may be one, so in an open
world their false cases stay unknown with that ontology loaded.
"""

from __future__ import annotations

import pytest

from kb import KnowledgeBase
from test_process import *  # noqa: F403  (the scenarios, collected again here)
from test_process import ONTOLOGY, RULES, SOMA, TRACEBOT_OWL

del test_insertion_skill_fails_when_a_required_step_fails  # noqa: F821
del test_grasp_feasible_then_unknown_then_false  # noqa: F821


@pytest.fixture(scope="module")
def kb():
    if not (SOMA.is_file() and TRACEBOT_OWL.is_file()):
        pytest.skip("SOMA.owl / TraceBotOntology.owl not found under ../shared/ontologies/external")
    with KnowledgeBase(ontologies=[SOMA, TRACEBOT_OWL, ONTOLOGY], rules=[RULES]) as base:
        yield base
