"""SWRL rule files in the human-readable syntax, evaluated: KnowRob's test.swrl on its swrl.owl."""

from __future__ import annotations

from pathlib import Path

import pytest

from kb import KnowledgeBase

KNOWROB = Path(__file__).resolve().parents[2] / "shared" / "ontologies" / "external" / "knowrob-test"


@pytest.mark.skipif(not (KNOWROB / "test.swrl").is_file(), reason="KnowRob's test.swrl not found")
def test_knowrob_rule_file_with_labels_and_builtins() -> None:
    ns = "http://knowrob.org/kb/swrl_test#"
    with KnowledgeBase(ontologies=[KNOWROB / "swrl.owl"], rules=[KNOWROB / "test.swrl"]) as kb:
        assert len(kb.ask("swrl_rule(L, H, _)")["solutions"]) == 11
        drivers = kb.ask(f"has_type(X, '{ns}Driver')")["solutions"]
        assert drivers == [{"X": {"@id": ns + "Fred"}}]                 # hasCar true
        assert kb.ask(f"has_type('{ns}Ernest', '{ns}Adult')")["truth"] == "true"   # greaterThan(18, 17)
        assert kb.ask(f"has_type('{ns}Ernest', '{ns}Driver')")["truth"] == "unknown"
        assert kb.ask(f"triple('{ns}Fred', '{ns}hasBrother', X)")["solutions"] == [{"X": {"@id": ns + "Ernest"}}]
        assert kb.ask(f"triple('{ns}Fred', '{ns}hasInternationalNumber', true)")["truth"] == "true"  # startsWith
        # The same file again adds nothing (told once per content).
        assert kb.load_rules(KNOWROB / "test.swrl")["rules"] == 0
