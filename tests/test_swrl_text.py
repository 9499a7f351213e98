"""SWRL rule files in the human-readable syntax (tracekb.kb.owl.swrl_text), on KnowRob's own test rules."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import rdflib

from tracekb.kb.errors import QueryError
from tracekb.kb.owl.swrl_text import parse_rules

KNOWROB_TEST = Path(__file__).resolve().parents[2] / "shared" / "ontologies" / "external" / "knowrob-test"
RULES = KNOWROB_TEST / "test.swrl"
ONTOLOGY = KNOWROB_TEST / "swrl.owl"

pytestmark = pytest.mark.skipif(
    not (RULES.exists() and ONTOLOGY.exists()),
    reason=f"KnowRob's test.swrl/swrl.owl not found under {KNOWROB_TEST} (../shared beside the checkout)",
)

NS = "http://knowrob.org/kb/swrl_test#"
DUL = "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#"
TYPE = "'http://www.w3.org/1999/02/22-rdf-syntax-ns#type'"
TRUE = "'true'^^'http://www.w3.org/2001/XMLSchema#boolean'"
PREFIXES = {"dul": DUL, "swrl_test": NS}
HEADER = f":- namespace('{NS}').\n"


def q(local: str, ns: str = NS) -> str:
    """A quoted IRI atom as the parser writes it."""
    return f"'{ns}{local}'"


def _local(iri: str) -> str:
    return iri.replace("/", "#").rsplit("#", 1)[-1]


@pytest.fixture(scope="module")
def iris() -> set[str]:
    graph = rdflib.Graph()
    graph.parse(ONTOLOGY, format="xml")
    return {str(t) for triple in graph for t in triple if isinstance(t, rdflib.URIRef)}


@pytest.fixture(scope="module")
def resolve(iris: set[str]):
    """The KB's rule: namespace#Name if known, else the one IRI with that local name."""

    def resolve(name: str, namespace: str | None) -> str:
        if "://" in name:
            return name
        prefix, sep, local = name.partition(":")
        if sep:
            if prefix not in PREFIXES:
                raise QueryError("existence_error", f"unknown prefix {prefix}")
            return PREFIXES[prefix] + local
        if namespace and namespace + name in iris:
            return namespace + name
        candidates = sorted(i for i in iris if _local(i) == name)
        if len(candidates) == 1:
            return candidates[0]
        if not candidates:
            raise QueryError("existence_error", f"unknown name {name}")
        raise QueryError("existence_error", f"ambiguous name {name}: {', '.join(candidates)}")

    return resolve


@pytest.fixture(scope="module")
def parsed(resolve) -> tuple[list[str], list[str]]:
    return parse_rules(RULES.read_text(), resolve)


def by_label(texts: list[str], label: str) -> str:
    [text] = [t for t in texts if t.startswith(f'rule("{label}",')]
    return text


def test_the_whole_knowrob_file_parses(parsed):
    texts, warnings = parsed
    assert warnings == []
    assert len(texts) == 11
    labels = [t.split('"')[1] for t in texts]
    assert labels == ["Person", "Hermaphrodite", "Driver", "DriverFred", "greaterThen", "Adult2",
                      "brother", "startsWith", "area", "BigRectangle", "makeOWLIndividual"]


def test_driver_names_resolve_namespace_first_then_by_unique_local_name(parsed):
    # Person is not in swrl_test#, so it is the one known Person: dul:Person.
    assert by_label(parsed[0], "Driver") == (
        f'rule("Driver",triple(V0,{TYPE},{q("Driver")}),'
        f'[triple(V0,{TYPE},{q("Person", DUL)}),triple(V0,{q("hasCar")},{TRUE})])')


def test_individuals_are_resolved_names(parsed):
    fred = q("Fred")
    assert by_label(parsed[0], "DriverFred") == (
        f'rule("DriverFred",triple({fred},{TYPE},{q("Driver")}),'
        f'[triple({fred},{TYPE},{q("Person", DUL)}),triple({fred},{q("hasCar")},{TRUE})])')


def test_adult2_nested_or_and_value(parsed):
    assert by_label(parsed[0], "Adult2") == (
        f'rule("Adult2",triple(V0,{TYPE},{q("Adult")}),'
        f'[has_type(V0,or([{q("Driver")},and([{q("Person", DUL)},value({q("hasChild")},{TRUE})])]))])')


def test_builtin_rule(parsed):
    assert by_label(parsed[0], "greaterThen") == (
        f'rule("greaterThen",triple(V0,{TYPE},{q("Adult")}),'
        f'[triple(V0,{TYPE},{q("Person", DUL)}),triple(V0,{q("hasAge")},V1),'
        f'builtin(greaterThan,[V1,17])])')
    assert 'builtin(startsWith,[V1,"+"])' in by_label(parsed[0], "startsWith")
    assert "builtin(makeOWLIndividual,[V1,V0])" in by_label(parsed[0], "makeOWLIndividual")


def test_variables_are_shared_between_body_and_head(parsed):
    assert by_label(parsed[0], "brother") == (
        f'rule("brother",triple(V0,{q("hasBrother")},V1),'
        f'[triple(V0,{TYPE},{q("Person", DUL)}),triple(V0,{q("hasSibling")},V1),'
        f'triple(V1,{TYPE},{q("Man")})])')
    # ?area is first bound by the built-in, and the head uses the same variable.
    assert by_label(parsed[0], "area") == (
        f'rule("area",triple(V0,{q("hasAreaInSquareMeters")},V3),'
        f'[triple(V0,{TYPE},{q("Rectangle")}),triple(V0,{q("hasWidthInMeters")},V1),'
        f'triple(V0,{q("hasHeightInMeters")},V2),builtin(multiply,[V3,V1,V2])])')


def test_cardinality_restrictions(resolve):
    texts, warnings = parse_rules(HEADER + (
        ":- { label: 'Only' }, Person(?x), (hasSibling exactly 0 Man)(?x) -> Singleton(?x).\n"
        ":- { label: 'Some' }, (hasParent min 2)(?x), (hasSibling max 1 (not Woman))(?x),\n"
        "   (hasParent some (Man or Woman))(?x), (hasSibling only Man)(?x) -> Child(?x).\n"
    ), resolve)
    assert warnings == []
    assert texts[0] == (
        f'rule("Only",triple(V0,{TYPE},{q("Singleton")}),'
        f'[triple(V0,{TYPE},{q("Person", DUL)}),has_type(V0,exactly(0,{q("hasSibling")},{q("Man")}))])')
    thing = "'http://www.w3.org/2002/07/owl#Thing'"
    assert texts[1] == (
        f'rule("Some",triple(V0,{TYPE},{q("Child")}),'
        f'[has_type(V0,min(2,{q("hasParent")},{thing})),'
        f'has_type(V0,max(1,{q("hasSibling")},not({q("Woman")}))),'
        f'has_type(V0,some({q("hasParent")},or([{q("Man")},{q("Woman")}]))),'
        f'has_type(V0,only({q("hasSibling")},{q("Man")}))])')


def test_and_binds_tighter_than_or_and_not_tightest(resolve):
    [text], _ = parse_rules(HEADER + "(not Man and Woman or Child)(?x) -> Adult(?x).", resolve)
    assert f"has_type(V0,or([and([not({q('Man')}),{q('Woman')}]),{q('Child')}]))" in text


def test_unknown_builtins_are_skipped_with_a_warning(resolve):
    texts, warnings = parse_rules(HEADER + (
        ":- { label: 'A' }, Person(?x) -> Adult(?x).\n"
        ":- { label: 'B' }, Person(?x), frobnicate(?x, 1, 2) -> Adult(?x).\n"
        ":- { label: 'C' }, Person(?x), swrlb:tokenize(?x, ?y) -> Adult(?x).\n"
        ":- { label: 'D' }, Man(?x) -> Adult(?x).\n"
    ), resolve)
    assert [t.split('"')[1] for t in texts] == ["A", "D"]
    assert len(warnings) == 2
    assert "line 3" in warnings[0] and "'B'" in warnings[0] and "unknown built-in frobnicate" in warnings[0]
    assert "line 4" in warnings[1] and "unknown built-in swrlb:tokenize" in warnings[1]


def test_prefixed_builtins_and_names(resolve):
    [text], warnings = parse_rules(
        "dul:Person(?p), swrlb:greaterThan(?p, 1.5), <http://knowrob.org/kb/swrl_test#hasAge>(?p, -3)"
        " -> 'http://knowrob.org/kb/swrl_test#Adult'(?p).", resolve)
    assert warnings == []
    assert text == (
        f'rule("rule 1",triple(V0,{TYPE},{q("Adult")}),'
        f'[triple(V0,{TYPE},{q("Person", DUL)}),builtin(greaterThan,[V0,1.5]),triple(V0,{q("hasAge")},-3)])')


def test_broken_rules_are_skipped_naming_their_line(resolve):
    texts, warnings = parse_rules(HEADER + (
        "%% first\n"
        ":- { label: 'A' }, Person(?x) -> Adult(?x).\n"
        ":- { label: 'B' },\n"
        "   Person(?x), hasAge(?x ?y) -> Adult(?x).\n"          # missing comma
        ":- { label: 'C' }, Man(?x) -> Adult(?x)\n"              # missing full stop
        ":- { label: 'D' }, (Man or )(?x) -> Adult(?x).\n"       # empty operand
        ":- { label: 'E' }, Woman(?x) -> Adult(?x).\n"
        "Person(?x) -> Adult(?x)\n"                              # last rule, no full stop
    ), resolve)
    assert [t.split('"')[1] for t in texts] == ["A", "E", "rule 6"]
    assert len(warnings) == 3
    assert warnings[0].startswith("line 5: syntax error") and "'?y'" in warnings[0]
    assert warnings[1].startswith("line 7: syntax error") and "':-'" in warnings[1]
    assert warnings[2].startswith("line 7: syntax error") and "')'" in warnings[2]


def test_unterminated_string_spoils_only_its_rule(resolve):
    texts, warnings = parse_rules(HEADER + (
        'Person(?x), hasName(?x, "Fred) -> Adult(?x).\n'
        "Man(?x) -> Adult(?x).\n"
    ), resolve)
    assert len(texts) == 1 and "Man" in texts[0]
    assert len(warnings) == 1 and warnings[0].startswith("line 2: syntax error")


def test_unresolvable_names_skip_the_rule_with_the_resolver_message(resolve):
    texts, warnings = parse_rules(HEADER + (
        "Person(?x), Unicorn(?x) -> Adult(?x).\n"
        "Person(?x), nope:Thing(?x) -> Adult(?x).\n"
        "Man(?x) -> Adult(?x).\n"
    ), resolve)
    assert len(texts) == 1
    assert warnings == ["line 2: rule 'rule 1' skipped: unknown name Unicorn",
                        "line 3: rule 'rule 2' skipped: unknown prefix nope"]


def test_names_are_resolved_in_the_current_namespace():
    seen: list[tuple[str, str | None]] = []

    def record(name: str, namespace: str | None) -> str:
        seen.append((name, namespace))
        return f"{namespace or 'none:'}{name}"

    parse_rules("A(?x) -> B(?x).\n:- namespace('http://ex.org/a#').\nC(?x) -> D(Fred).\n"
                ":- namespace(<http://ex.org/b#>).\ndul:E(?x) -> p(?x, x).", record)
    assert seen == [("A", None), ("B", None),
                    ("C", "http://ex.org/a#"), ("Fred", "http://ex.org/a#"), ("D", "http://ex.org/a#"),
                    ("dul:E", "http://ex.org/b#"), ("x", "http://ex.org/b#"), ("p", "http://ex.org/b#")]


def test_strings_are_escaped(resolve):
    [text], warnings = parse_rules(HEADER + (
        ":- { label: 'Say \"hi\" it\\'s' },\n"
        "   Person(?p), hasName(?p, \"O'Neil \\\"the\\\" \\\\ one\\n\") -> Adult(?p).\n"
    ), resolve)
    assert warnings == []
    assert text.startswith('rule("Say \\"hi\\" it\'s",')
    assert f'triple(V0,{q("hasName")},"O\'Neil \\"the\\" \\\\ one\\n")' in text


def test_label_less_rules_and_rules_without_neck(resolve):
    texts, warnings = parse_rules(HEADER + (
        ":- Person(?x) -> Adult(?x).\n"
        ":- { label: 'Named' }, Man(?x) -> Adult(?x).\n"
        "Woman(?x), hasSibling(?x, ?y) -> hasBrother(?x, ?y), Adult(?x).\n"
    ), resolve)
    assert warnings == []
    assert [t.split('"')[1] for t in texts] == ["rule 1", "Named", "rule 3", "rule 3"]
    assert texts[2].startswith(f'rule("rule 3",triple(V0,{q("hasBrother")},V1),')
    assert texts[3].startswith(f'rule("rule 3",triple(V0,{TYPE},{q("Adult")}),')


def test_heads_that_are_not_facts_are_skipped(resolve):
    texts, warnings = parse_rules(HEADER + (
        "Person(?x) -> (Man or Woman)(?x), Adult(?x).\n"
        "Person(?x) -> Child(?y).\n"
    ), resolve)
    assert len(texts) == 1 and texts[0].startswith(f'rule("rule 1",triple(V0,{TYPE},{q("Adult")})')
    assert "is not a fact" in warnings[0]
    assert "head variable ?y does not occur in the body" in warnings[1]


def test_defined_declarations_name_classes_and_properties(resolve):
    texts, warnings = parse_rules(HEADER + (
        ":- defined(Adult/1, hasBrother/2).\n"
        ":- defined(dul:Person/1).\n"
        "Person(?x) -> Adult(?x).\n"
    ), resolve)
    assert warnings == []
    assert texts[:3] == [f'defined({q("Adult")},1)', f'defined({q("hasBrother")},2)',
                         f'defined({q("Person", DUL)},1)']
    assert texts[3].startswith('rule("rule 1",')


def test_bad_defined_declarations_are_skipped_with_a_warning(resolve):
    texts, warnings = parse_rules(HEADER + (
        ":- defined(Adult/3).\n"
        ":- defined(Adult).\n"
        ":- defined(Unicorn/1).\n"
        ":- defined(Adult/).\n"
        "Person(?x), hasAge(?x, Fred/1) -> Adult(?x).\n"
        "Person(?x) -> Adult(?x).\n"
    ), resolve)
    assert texts == [t for t in texts if t.startswith("rule(")] and len(texts) == 1
    assert warnings[0] == "line 2: defined/1 takes Name/1 (a class) or Name/2 (a property); skipped"
    assert warnings[1] == "line 3: defined/1 takes Name/1 (a class) or Name/2 (a property); skipped"
    assert warnings[2] == "line 4: defined Unicorn/1 skipped: unknown name Unicorn"
    assert warnings[3].startswith("line 5: syntax error: expected an arity after '/'")
    assert warnings[4] == "line 6: rule 'rule 2' skipped: Fred/1 is not an argument"


@pytest.mark.skipif(shutil.which("swipl") is None, reason="swipl not installed")
def test_every_rule_text_reads_as_prolog(parsed, resolve):
    extra, _ = parse_rules(HEADER + (
        "Person(?p), (hasSibling exactly 0 Man)(?p), hasName(?p, \"a 'b' \\\"c\\\"\"),"
        " lessThan(?p, -2.5e-3) -> Adult(?p).\n"), resolve)
    for text in parsed[0] + extra:
        result = subprocess.run(
            ["swipl", "-q", "-g", "op(650,xfx,^^)", "-g", "read_term(user_input, T, []), print(ok), halt",
             "-t", "halt(1)"],
            input=text + " .\n", capture_output=True, text=True, timeout=60)
        assert (result.returncode, result.stdout) == (0, "ok"), (text, result.stderr)
