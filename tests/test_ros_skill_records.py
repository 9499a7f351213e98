"""The skill tracer without ROS: its YAML configuration and the NEEM tells of a goal, read
back through the episode views (`tracekb.kb.neem.episodes.tree`) of a real engine."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from tracekb.client import neem
from tracekb.kb import KnowledgeBase
from tracekb.kb.neem import episodes
from tracekb.service.ros.skills import (
    ABORTED,
    PREEMPTED,
    SUCCEEDED,
    ConfigError,
    GoalRecord,
    Skill,
    decide,
    load_config,
)

TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
GOOD = """\
episode: sterility-test-42
actions:
  /pick:
    type: tracekb_test_msgs/Pick
    task: soma:Grasping
    participants: [object]
    parameters: [force]
    results: [grasped]
    gate: warn
  place:
    type: tracekb_test_msgs/Pick
    task: soma:Placing
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "skills.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_configuration(tmp_path: Path) -> None:
    config = load_config(write(tmp_path, GOOD))
    assert config.episode == "sterility-test-42"
    pick, place = config.skills
    assert (pick.namespace, pick.type, pick.task, pick.participants, pick.parameters, pick.results, pick.gate,
            pick.line) == ("/pick", "tracekb_test_msgs/Pick", "soma:Grasping", ("object",), ("force",),
                           ("grasped",), "warn", 3)
    assert (place.namespace, place.gate, place.participants) == ("/place", None, ())


@pytest.mark.parametrize("text, line, words", [
    ("actions: [\n", 2, "not YAML"),
    ("", 1, "empty"),
    ("episode: x\n", 1, "needs `actions:`"),
    ("actions:\n  /pick:\n    type: a/B\n    tsk: soma:Grasping\n", 4, "unknown key 'tsk'"),
    ("actions:\n  /pick:\n    type: a/B\n    task: x\n    gate: never\n", 5, "refuse, warn, run"),
    ("actions:\n  /pick:\n    task: x\n", 2, "needs `type:`"),
    ("actions:\n  /pick:\n    type: Pick\n    task: x\n", 3, "package/Name"),
    ("actions:\n  /pick:\n    type: a/B\n    task: x\n    parameters: force\n", 5, "a list of field names"),
    ("actions:\n  /pick: {type: a/B, task: x}\n  /pick: {type: a/C, task: y}\n", 2, "given twice"),
    ("actions: {}\n", 1, "lists no action"),
    ("actions:\n  /pick:\n    type: a/B\n    task: \"\"\n", 4, "non-empty string"),
    ("colour: red\nactions:\n  /pick: {type: a/B, task: x}\n", 1, "unknown key 'colour'"),
])
def test_a_bad_configuration_names_its_line(tmp_path: Path, text: str, line: int, words: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    message = str(caught.value)
    assert message.startswith(f"{path}:{line}: ") and words in message and "\n" not in message, message


@pytest.mark.parametrize("truth, policy, decision", [
    ("true", "refuse", "ran"), ("false", "run", "refused"), ("unknown", "refuse", "refused"),
    ("unknown", "warn", "warned"), ("unknown", "run", "ran"),
])
def test_the_gates_decision(truth: str, policy: str, decision: str) -> None:
    assert decide(truth, policy) == decision


SKILL = Skill("/pick", "tracekb_test_msgs/Pick", "soma:Grasping", 1, participants=("object",),
              parameters=("force",), results=("grasped",))


def goal(object: str, force: float) -> SimpleNamespace:
    """A stand-in for a generated goal message: the fields it has, in `__slots__`."""
    message = SimpleNamespace(object=object, force=force)
    message.__slots__ = ["object", "force"]
    return message


def test_goals_as_neem_actions() -> None:
    """Succeeded, aborted and preempted goals read back as ep.traceable's actions do:
    succeeded, failed with the status text, cancelled (SOMA's word) with it."""
    episode = neem.mint("Episode")
    with KnowledgeBase() as kb:
        kb.tell(neem.episode_start(episode, "skills", 100.0))
        records = []
        for n, (status, text) in enumerate([(SUCCEEDED, "grasped"), (ABORTED, "force must be positive"),
                                            (PREEMPTED, "stopped by the operator")]):
            record = GoalRecord.of_goal(SKILL, f"goal-{n}", goal(f"cup_{n}", 2.5 - 3 * n), episode, 100.0 + n)
            kb.tell(record.start_query())
            record.output("grasped", status == SUCCEEDED)
            kb.tell(record.end_query(status, text, 100.5 + n))
            records.append(record)
        tree = episodes.tree(episodes.facts(kb, str(episode)))
    nodes = {node["iri"]: node for node in tree["children"]}
    ok, aborted, preempted = (nodes[str(r.action)] for r in records)
    assert (ok["label"], ok["state"], ok["exception"], ok["begin"], ok["end"]) == ("/pick", "succeeded", None,
                                                                                   100.0, 100.5)
    assert ok["participants"][0]["iri"] == TB + "cup_0" and ok["inputs"]["force"] == 2.5
    assert ok["outputs"] == {"grasped": True, "status_text": "grasped"}
    assert (aborted["state"], aborted["exception"]) == ("failed", "aborted: force must be positive")
    assert (preempted["state"], preempted["exception"]) == ("cancelled", "preempted: stopped by the operator")
    assert preempted["outputs"] == {"grasped": False}


def test_a_refused_goal() -> None:
    episode = neem.mint("Episode")
    with KnowledgeBase() as kb:
        kb.tell(neem.episode_start(episode, "skills", 100.0))
        record = GoalRecord.of_goal(SKILL, "g", goal("cup", 1.0), episode, 100.0)
        kb.tell(record.start_query())
        kb.tell(record.feasibility_query("unknown", "refuse", "refused", {"truth": "unknown"}))
        kb.tell(record.refused_query("unknown", "refuse", 100.1))
        [node] = episodes.tree(episodes.facts(kb, str(episode)))["children"]
    assert node["state"] == "failed"
    assert node["exception"] == (f"refused: is_feasible('{record.action}') is unknown and the gate's policy "
                                 "for unknown is refuse")
    assert node["outputs"] == {}
    assert node["feasibility"] == {"answer": "unknown", "policy": "refuse", "decision": "refused",
                                   "explanation": '{"truth":"unknown"}'}
