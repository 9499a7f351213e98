"""rosprolog's encoding of bindings, read back from the engine's own term text (no ROS needed)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tracekb.kb import KnowledgeBase
from tracekb.service.ros.encoding import TermSyntaxError, encode_solution, encode_value, query_variables, read_term

TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"


def _encoded(kb: KnowledgeBase, query: str) -> dict:
    [solution] = kb.ask(query)["solutions"]
    return json.loads(encode_solution(solution))


def test_engine_terms_in_rosprolog_encoding(kb: KnowledgeBase) -> None:
    got = _encoded(kb, "X = f('A b', \"it's\", -3, 1.5e10, [p, q|_], {a}, (x :- y, z), -(1), - a, "
                       "'x'^^xsd:string, a = b, (c ; d))")
    assert got == {"X": {"term": [
        "f", "A b", '"it\'s"', -3, 1.5e10, {"term": ["[|]", "p", {"term": ["[|]", "q", "_"]}]},
        {"term": ["{}", "a"]}, {"term": [":-", "x", {"term": [",", "y", "z"]}]}, {"term": ["-", 1]},
        {"term": ["-", "a"]}, '"x"',  # an xsd:string literal is a string
        {"term": ["=", "a", "b"]}, {"term": [";", "c", "d"]}]}}


def test_values_of_the_http_encoding() -> None:
    assert encode_value({"@id": TB + "a"}) == TB + "a"
    assert encode_value("a \"quoted\" text") == '"a \\"quoted\\" text"'
    assert encode_value([1, 2.5, {"@id": "x"}]) == [1, 2.5, "x"]
    assert encode_value({"@value": "5", "@type": "http://t"}) == {"term": ["^^", "5", "http://t"]}
    assert encode_value({"term": "_G123"}) == "_"
    assert encode_solution({"X": 1, "_Y": 2}) == '{"X": 1}'
    assert json.loads(encode_solution({"X": 1}, ["X", "Free"])) == {"X": 1, "Free": "_"}
    assert query_variables("triple(S, 'Not a Var', \"Nor This\"), _Skip = S, T = [S|_]") == ["S", "T"]


def test_unreadable_text_is_an_error() -> None:
    with pytest.raises(TermSyntaxError):
        read_term("f(a")
    with pytest.raises(TermSyntaxError):
        read_term("a b")


def test_other_commands_never_import_ros() -> None:
    """The ROS wing is imported by `tracekb ros` alone, so the rest needs no rospy."""
    code = ("import sys, tracekb.service.cli as cli; cli.main(['ask', '--memory', 'true']); "
            "print(sorted(m for m in ('rospy', 'tracekb.service.ros.node', 'genpy') if m in sys.modules))")
    ran = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert ran.returncode == 0, ran.stderr
    assert ran.stdout.strip().splitlines()[-1] == "[]"
