"""Focused explanations (issue 16, item 6): `explain: true` holds the decisive atoms, grouped by
rule; `explain: "all"` every atom the rule bodies miss (QUERY_LANGUAGE.md section 5).

Over a real `tracekb serve` (the process ontology and rule base, as it always loads them): the
report's section 6.4 dialogue run as written, the seed's grasp example, the REPL's `:why` and
`:why all`, and the audit report with and without `?explain=all`.
"""

from __future__ import annotations

import html
import json
import re
import subprocess
from collections.abc import Iterator
from pathlib import Path

import httpx
import neem_data
import pytest
from server import TRACEKB, Server
from test_repl import finish, spawn
from test_report_dialogue import REPORT, dialogue

from tracekb.client import KBClient, KBError
from tracekb.kb import KnowledgeBase, QueryError

ADMIN = "explanations-admin-secret"
ROOT = Path(__file__).resolve().parents[1]
ONTOLOGY, RULES = ROOT / "ontology" / "tracebot-process.ttl", ROOT / "rules" / "tracebot-process.swrl"
#: The seed's grasp example: a Grasping plan step with a Canister as its parameter, no fluent told.
GRASP = ("[has_type(tracebot:can1, tracebot:'Canister'), has_type(tracebot:grasp1, tracebot:'PlanStep'),"
         " has_type(tracebot:task1, soma:'Grasping'), triple(tracebot:grasp1, dul:executesTask, tracebot:task1),"
         " triple(tracebot:grasp1, tracebot:has_parameter, tracebot:can1)]")


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = Server("--data", str(tmp_path_factory.mktemp("explain") / "data"), admin=ADMIN).start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture(scope="module")
def kb(server: Server) -> Iterator[KBClient]:
    with KBClient(server.url, ADMIN) as client:
        yield client


def missing(explanation: dict) -> list[tuple[str, str]]:
    """(rule, missing atom) of each missing entry."""
    return [(item.get("rule", ""), item["missing"]) for item in explanation["because"] if "missing" in item]


def test_the_report_dialogue_explains_with_the_actions_class_only(kb: KBClient) -> None:
    if not REPORT.is_file():
        pytest.skip(f"the report {REPORT} not found (../shared beside the checkout)")
    tell_action, tell_object, ask = dialogue()
    kb.tell(tell_action)
    kb.tell(tell_object)
    focused = kb.ask(ask, explain=True)
    full = kb.ask(ask, explain="all")
    assert focused.truth == full.truth == "unknown"
    decisive, everything = missing(focused.explanation), missing(full.explanation)
    rules = {rule for rule, _ in everything}
    # Same shape as before: `{missing, rule}` entries after the `undecided` head.
    assert focused.explanation["truth"] == "unknown" and "undecided" in focused.explanation["because"][0]
    # No rule applies (nothing says what the action is): each gives the one fact that decides
    # whether it can: the action's class.  Nothing about verifications of some other thing.
    assert sorted(rule for rule, _ in decisive) == sorted(rules), decisive
    action = "tracebot:'GraspingX1GH07'"
    assert all(atom.startswith(f"triple({action}, rdf:type, ") for _, atom in decisive), decisive
    # The full list is the one the issue found unreadable: it names every body atom.
    assert len(everything) > 4 * len(decisive)
    assert any("VerifyFoilRemoved" in atom for _, atom in everything)
    assert set(decisive) <= set(everything)
    # Asked open, as the issue wrote it: some action's class decides, one atom per rule again.
    open_question = kb.ask("kb_call([is_successful(A)])", explain=True)
    assert open_question.truth == "unknown"
    assert sorted(missing(open_question.explanation)) == sorted(
        (rule, atom.replace(action, "_")) for rule, atom in decisive)


def test_the_grasp_example_names_the_missing_fluent_in_a_handful_of_atoms(kb: KBClient) -> None:
    kb.tell(GRASP)
    focused = kb.ask("is_feasible(tracebot:grasp1)", explain=True)
    full = kb.ask("is_feasible(tracebot:grasp1)", explain="all")
    assert focused.truth == full.truth == "unknown"
    decisive = missing(focused.explanation)
    assert 1 <= len(decisive) <= 5, decisive
    assert {rule for rule, _ in decisive} == {"Precondition:Grasping"}
    atoms = [atom for _, atom in decisive]
    assert len(set(atoms)) == len(atoms)
    assert any('has_fluent_type, "Free_graspable"' in atom for atom in atoms), atoms
    assert any("tracebot:about, tracebot:can1" in atom for atom in atoms), atoms
    # The branches for parameters and tasks not told (open links) need more facts: left out.
    assert not any("has_parameter" in atom or "executesTask" in atom for atom in atoms), atoms
    everything = [atom for _, atom in missing(full.explanation)]
    assert any("tracebot:has_parameter" in atom for atom in everything)
    assert len(everything) > len(atoms)


def test_a_false_answer_keeps_one_refutation_per_branch(kb: KBClient) -> None:
    # No verification and, in the state it reads, no fluent: the grasp's own success rules
    # (verifier, postcondition) are refuted as well as those of the other classes.
    kb.tell(GRASP)
    kb.tell("[closed(triple(tracebot:grasp1, tracebot:isVerifiedBy, _)),"
            " closed(triple(tracebot:'CurrentState', tracebot:has_fluent, _))]")
    reply = kb.ask("is_successful(tracebot:grasp1)", explain=True)
    assert reply.truth == "false"
    refutations = [item for item in reply.explanation["because"] if "rule" in item]
    rules = {item["rule"] for item in refutations}
    assert {"Success:OpenPack", "Success:Grasping", "Postcondition:Grasping"} <= rules, rules
    assert len(refutations) == len({json.dumps(item, sort_keys=True) for item in refutations})


def test_a_composite_step_names_the_missing_verdict_of_its_sub_step() -> None:
    # Unpacking is the pack opened (verified) and the kit removed (its verification not reported).
    with KnowledgeBase(ontologies=[ONTOLOGY], rules=[RULES]) as base:
        base.tell("[has_type(tracebot:u1, tracebot:'UnpackKit'), has_type(tracebot:o1, tracebot:'OpenPack'),"
                  " has_type(tracebot:r1, tracebot:'RemoveKit'), triple(tracebot:u1, tracebot:hasOpenPackStep, tracebot:o1),"
                  " triple(tracebot:u1, tracebot:hasRemoveKitStep, tracebot:r1),"
                  " has_type(tracebot:v1, tracebot:'VerifyFoilRemoved'), triple(tracebot:o1, tracebot:isVerifiedBy, tracebot:v1),"
                  " triple(tracebot:v1, tracebot:hasVerificationResult, true),"
                  " has_type(tracebot:v2, tracebot:'VerifyAllPartsPresent'), triple(tracebot:r1, tracebot:isVerifiedBy, tracebot:v2)]")
        reply = base.ask("is_successful(tracebot:u1)", explain=True)
    assert reply["truth"] == "unknown"
    assert {"rule": "Success:UnpackKit"} in reply["explanation"]["because"]
    assert missing(reply["explanation"]) == [
        ("Success:RemoveKit", "triple(tracebot:v2, tracebot:hasVerificationResult, true^^xsd:boolean)")]


def test_explain_takes_true_false_or_all_and_refuses_anything_else(server: Server, kb: KBClient) -> None:
    headers = {"Authorization": f"Bearer {ADMIN}"}
    for explain in ("some", 2, None):
        r = httpx.post(server.url + "/ask", json={"query": "is_action(X)", "explain": explain}, headers=headers)
        assert r.status_code == 400 and r.json()["error"]["type"] == "type_error", r.text
    r = httpx.post(server.url + "/ask", json={"query": "triple(a, p, q)", "explain": "all"}, headers=headers)
    assert r.status_code == 200 and r.json()["explanation"]["truth"] == "unknown"
    with pytest.raises(KBError) as refused:
        kb.ask("is_action(X)", explain="everything")  # type: ignore[arg-type]
    assert refused.value.status == 400 and refused.value.type == "type_error"


def test_the_engine_refuses_an_explain_it_does_not_know() -> None:
    with KnowledgeBase() as base:
        with pytest.raises(QueryError) as refused:
            base.ask("triple(a, p, q)", explain="yes")  # type: ignore[arg-type]
        assert refused.value.type == "type_error"
        assert "explanation" not in base.ask("triple(a, p, q)")


def test_why_groups_by_rule_and_why_all_shows_every_atom(tmp_path: Path) -> None:
    data = tmp_path / "data"
    with KnowledgeBase(data_dir=data, ontologies=[ONTOLOGY], rules=[RULES]) as base:
        base.tell(GRASP)
    child = spawn("--data", str(data), home=tmp_path)
    child.sendline("is_feasible(tracebot:grasp1).")
    child.expect(r"unknown\.")
    child.sendline(":why")
    child.expect(r"rule Precondition:Grasping:\s+missing\s+triple\(tracebot:'CurrentState'")
    child.expect(r"\?- ")
    assert "has_parameter" not in child.before
    child.sendline(":why all")
    child.expect(r"missing\s+triple\(tracebot:grasp1, tracebot:has_parameter, _\)")
    child.expect(r"\?- ")
    child.sendline(":why everything")
    child.expect("unknown command :why")
    finish(child)


def test_the_command_line_explains_focused_or_all(tmp_path: Path) -> None:
    data = tmp_path / "data"
    with KnowledgeBase(data_dir=data, ontologies=[ONTOLOGY], rules=[RULES]) as base:
        base.tell(GRASP)
    replies = {}
    for flags in (["--explain"], ["--explain", "all"], ["--explain", "most"]):
        run = subprocess.run([str(TRACEKB), "ask", "is_feasible(tracebot:grasp1)", "--data", str(data), *flags],
                             capture_output=True, text=True, timeout=120)
        replies[" ".join(flags)] = run
    focused, full = (json.loads(replies[k].stdout)["explanation"] for k in ("--explain", "--explain all"))
    assert len(missing(focused)) == 4 and len(missing(full)) > 4
    refused = replies["--explain most"]
    assert refused.returncode == 2 and "invalid choice: 'most'" in refused.stderr


def feasibility_lines(page: str) -> list[str]:
    """The `Because` lines of the report's feasibility table."""
    rows = re.findall(r'<tr class="feasibility".*?</tr>', page, flags=re.S)
    return [html.unescape(line) for row in rows for line in re.findall(r"<code>(.*?)</code>", row, flags=re.S)]


def test_the_report_shows_the_decisive_atoms_and_all_of_them_on_request(server: Server, tmp_path: Path) -> None:
    # Feasibility is asked as of when the KB learned of the grasp: the robot told that it is a
    # plan step a moment later, so then its class was what decided whether the rule applies.
    rec = neem_data.record(server.url, ADMIN, tmp_path / "outbox.sqlite", name="explained-episode")
    with KBClient(server.url, ADMIN) as kb:
        focused, full = feasibility_lines(kb.report(rec.id)), feasibility_lines(kb.report(rec.id, explain="all"))
    grasp = rec.grasp.rsplit("#", 1)[1]
    assert focused == [f"missing triple(tracebot:'{grasp}', rdf:type, tracebot:'PlanStep')"
                       " (rule Precondition:Grasping)"], focused
    assert set(focused) < set(full), full
    # (The run's state is closed, so its missing Free_graspable fluent refutes rather than misses.)
    assert any("Precondition:Grasping" in line for line in full) and any("RemoveKit" in line for line in full), full
    r = httpx.get(f"{server.url}/neems/{rec.id}/report", params={"explain": "most"},
                  headers={"Authorization": f"Bearer {ADMIN}"})
    assert r.status_code == 400 and r.json()["error"]["type"] == "type_error"
