"""SWRL rule files in the human-readable syntax, evaluated: KnowRob's test.swrl on its swrl.owl."""

from __future__ import annotations

from pathlib import Path

import pytest

from tracekb.kb import KnowledgeBase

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


# --- defined(Name/Arity): heads a rule file declares completed (QUERY_LANGUAGE.md section 6) ----

DEF = "http://example.org/def#"
DEF_ONTOLOGY = f"""@prefix ex: <{DEF}> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
ex:Canister a owl:Class . ex:Sterile a owl:Class . ex:Released a owl:Class . ex:Suspect a owl:Class .
ex:passedTest a owl:DatatypeProperty, owl:FunctionalProperty ; rdfs:range xsd:boolean .
ex:hasStatus a owl:ObjectProperty .
"""
DEF_RULES = f""":- namespace('{DEF}').
:- defined(Sterile/1, hasStatus/2).
:- defined(Released/1).
:- {{ label: 'Sterile' }}, Canister(?c), passedTest(?c, true) -> Sterile(?c).
:- {{ label: 'Status' }}, Canister(?c), passedTest(?c, true) -> hasStatus(?c, ok).
:- {{ label: 'Released' }}, Canister(?c), Sterile(?c) -> Released(?c).
:- {{ label: 'Suspect' }}, Canister(?c), passedTest(?c, false) -> Suspect(?c).
"""


def d(local: str) -> str:
    return f"'{DEF}{local}'"


def defined_base(folder: Path, data_dir: Path | None = None) -> KnowledgeBase:
    (folder / "def.ttl").write_text(DEF_ONTOLOGY)
    (folder / "def.swrl").write_text(DEF_RULES)
    return KnowledgeBase(data_dir=data_dir, ontologies=[folder / "def.ttl"], rules=[folder / "def.swrl"])


def tell_canisters(kb: KnowledgeBase) -> None:
    kb.tell(f"[has_type({d('c1')}, {d('Canister')}), triple({d('c1')}, {d('passedTest')}, true),"
            f" has_type({d('c2')}, {d('Canister')}), triple({d('c2')}, {d('passedTest')}, false),"
            f" has_type({d('c3')}, {d('Canister')})]")


def test_defined_class_and_property_heads_are_completed(tmp_path: Path) -> None:
    with defined_base(tmp_path) as kb:
        tell_canisters(kb)
        assert kb.ask(f"has_type({d('c1')}, {d('Sterile')})")["truth"] == "true"
        reply = kb.ask(f"has_type({d('c2')}, {d('Sterile')})", explain=True)
        assert reply["truth"] == "false", reply               # every body false: completed
        assert {"completed": {"@id": DEF + "Sterile"}} in reply["explanation"]["because"]
        reply = kb.ask(f"has_type({d('c3')}, {d('Sterile')})", explain=True)
        assert reply["truth"] == "unknown", reply
        assert any(item.get("rule") == "Sterile" and "passedTest" in item.get("missing", "")
                   for item in reply["explanation"]["because"]), reply
        assert kb.ask(f"triple({d('c1')}, {d('hasStatus')}, {d('ok')})")["truth"] == "true"
        assert kb.ask(f"triple({d('c2')}, {d('hasStatus')}, {d('ok')})")["truth"] == "false"
        assert kb.ask(f"holds({d('c3')}, {d('hasStatus')}, {d('ok')})")["truth"] == "unknown"
        # A defined head inside another defined head's body: false propagates.
        assert kb.ask(f"has_type({d('c2')}, {d('Released')})")["truth"] == "false"
        assert kb.ask(f"has_type({d('c1')}, {d('Released')})")["truth"] == "true"
        # Suspect is not declared defined: a false body leaves it open.
        assert kb.ask(f"has_type({d('c1')}, {d('Suspect')})")["truth"] == "unknown"
        # A told negative fact refutes a defined head, a told fact makes it true.
        kb.tell(f"[has_type({d('c3')}, {d('Sterile')}), \\+ has_type({d('c4')}, {d('Sterile')})]")
        assert kb.ask(f"has_type({d('c3')}, {d('Sterile')})")["truth"] == "true"
        assert kb.ask(f"has_type({d('c4')}, {d('Sterile')})")["truth"] == "false"


def test_defined_declarations_are_journaled_and_snapshotted(tmp_path: Path) -> None:
    data = tmp_path / "data"
    with defined_base(tmp_path, data) as kb:
        assert kb.load_rules(tmp_path / "def.swrl")["rules"] == 0     # told once per content
        tell_canisters(kb)
    with defined_base(tmp_path, data) as kb:                          # from the snapshot
        assert kb.ask(f"has_type({d('c2')}, {d('Sterile')})")["truth"] == "false"
    (data / "snapshot.kbs").unlink()
    with defined_base(tmp_path, data) as kb:                          # from the journal alone
        assert kb.ask(f"has_type({d('c2')}, {d('Sterile')})")["truth"] == "false"


def test_a_rule_file_reports_its_rules_not_its_declarations(tmp_path: Path) -> None:
    (tmp_path / "def.ttl").write_text(DEF_ONTOLOGY)
    (tmp_path / "def.swrl").write_text(DEF_RULES)
    with KnowledgeBase(ontologies=[tmp_path / "def.ttl"]) as kb:
        loaded = kb.load_rules(tmp_path / "def.swrl")
        assert loaded["rules"] == 4 and loaded["warnings"] == []


REACH_RULES = """:- namespace('http://example.org/reach#').
:- { label: 'Reach:base' }, linked(?x, ?y) -> reaches(?x, ?y).
:- { label: 'Reach:step' }, linked(?x, ?y), reaches(?y, ?z) -> reaches(?x, ?z).
"""


def test_a_recursive_rule_on_a_cycle_finds_every_solution(tmp_path: Path) -> None:
    """a -> b -> c -> a: every node reaches every node, whichever argument is unbound."""
    rules = tmp_path / "reach.swrl"
    rules.write_text(REACH_RULES)
    ex = "http://example.org/reach#"
    with KnowledgeBase(rules=[rules]) as base:
        base.tell(f"[triple('{ex}a', '{ex}linked', '{ex}b'), triple('{ex}b', '{ex}linked', '{ex}c'),"
                  f" triple('{ex}c', '{ex}linked', '{ex}a')]")
        nodes = {f"{ex}{n}" for n in "abc"}
        for query, var in ((f"holds(X, '{ex}reaches', '{ex}a')", "X"), (f"holds('{ex}a', '{ex}reaches', Y)", "Y"),
                           (f"triple(X, '{ex}reaches', '{ex}b')", "X")):
            reply = base.ask(query)
            assert reply["truth"] == "true"
            assert {s[var]["@id"] for s in reply["solutions"]} == nodes, query
        pairs = {(s["X"]["@id"], s["Y"]["@id"]) for s in base.ask(f"holds(X, '{ex}reaches', Y)")["solutions"]}
        assert pairs == {(s, o) for s in nodes for o in nodes}
