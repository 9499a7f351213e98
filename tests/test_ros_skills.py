"""Traced skill actions: a small actionlib skill server's goals become NEEM actions, and the
gate refuses an infeasible one.

The skill (`tests/ros_interfaces/tracekb_test_msgs/action/Pick.action`) is generated with
genpy into a temporary directory, as `make` generates the node's own.  Its server runs in
this process (a real actionlib server on the test's rosmaster); `tracekb ros --skills` runs
as its own process over a real `tracekb serve` with the process ontology and rules, and the
NEEM is read back from the service (`GET /neems/{id}`).
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from server import Server

rospy = pytest.importorskip("rospy", reason="ROS 1 is not installed (make installs Debian's python3-rospy)")
actionlib = pytest.importorskip("actionlib", reason="actionlib is not installed (make installs python3-actionlib)")
tracekb_msg = pytest.importorskip("tracekb_msgs.msg", reason="tracekb_msgs not generated (run make)")
if shutil.which("rosmaster") is None:
    pytest.skip("rosmaster is not installed (make installs Debian's python3-rosmaster)", allow_module_level=True)

from actionlib_msgs.msg import GoalStatus  # noqa: E402  (after the skips: only there when ROS is)
from ros_support import PROCESS, READY_WITHIN, ROOT, TRACEKB, Node, join, master, wait  # noqa: E402

from tracekb.client import KBClient  # noqa: E402
from tracekb.service.ros import install  # noqa: E402

TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"
TRUE, FALSE = "'true'^^xsd:boolean", "'false'^^xsd:boolean"
SKILLS = """\
episode: skills under test
actions:
  /pick:                              # traced and gated: refuse what is not known feasible
    type: tracekb_test_msgs/Pick
    task: soma:Grasping
    participants: [object]
    parameters: [force]
    results: [grasped, note]
    types: [tracebot:PlanStep]
    step_parameters: [object]
    gate: refuse
  /pick_lenient:                      # the same skill, gated with the policy warn
    type: tracekb_test_msgs/Pick
    task: soma:Grasping
    participants: [object]
    types: [tracebot:PlanStep]
    step_parameters: [object]
    gate: warn
  /pick_raw:                          # driven by hand below: a result that never comes
    type: tracekb_test_msgs/Pick
    task: soma:Grasping
    participants: [object]
"""


@pytest.fixture(scope="module")
def pick(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The test skill's generated classes (genpy, into a temporary directory on sys.path)."""
    site = tmp_path_factory.mktemp("ros-test-msgs")
    install.generate(site, ROOT / "tests" / "ros_interfaces", ["tracekb_test_msgs"])
    sys.path.insert(0, str(site))
    import tracekb_test_msgs.msg

    tracekb_test_msgs.msg.site = site
    return tracekb_test_msgs.msg


class SkillServer:
    """The robot's skill, at `namespace`: force 0 is rejected, negative aborted, 100 or more
    runs until cancelled, anything else succeeds."""

    def __init__(self, pick: Any, namespace: str) -> None:
        self.pick = pick
        self.goals: list[str] = []
        self.server = actionlib.ActionServer(namespace, pick.PickAction, self._goal, self._cancel, auto_start=False)
        self.server.start()

    def _goal(self, handle: Any) -> None:
        goal = handle.get_goal()
        self.goals.append(goal.object)
        if goal.force == 0:
            handle.set_rejected(self.pick.PickResult(note="no force"), "no force given")
            return
        handle.set_accepted("picking")
        handle.publish_feedback(self.pick.PickFeedback(stage="closing"))
        if goal.force < 0:
            handle.set_aborted(self.pick.PickResult(grasped=False, note="bad force"), "force must be positive")
        elif goal.force < 100:
            handle.set_succeeded(self.pick.PickResult(grasped=True, note=f"holding {goal.object}"), "grasped")

    def _cancel(self, handle: Any) -> None:
        handle.set_canceled(self.pick.PickResult(grasped=False, note="stopped"), "stopped by the operator")


@pytest.fixture(scope="module")
def world(pick: Any, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """A service with the process rules and a world state, the skill servers, the tracing node."""
    env = master()
    join()
    env["PYTHONPATH"] = os.pathsep.join([str(pick.site), env.get("PYTHONPATH", "")])
    config = tmp_path_factory.mktemp("skills") / "skills.yaml"
    config.write_text(SKILLS, encoding="utf-8")
    with Server("--memory", *PROCESS, admin=secrets.token_urlsafe(24)) as service:
        http = KBClient(service.url, service.token, outbox=tmp_path_factory.mktemp("outbox") / "outbox.sqlite")
        # The report's grasp precondition (figure 6.4): a canister is graspable while its
        # Free_graspable fluent in the current state is true; false and unknown otherwise.
        # Each fluent is about one canister (closed), so the others' fluents do not decide it.
        facts = []
        for canister in ("canister_ok", "canister_held", "canister_unknown", "canister_slow", "canister_many"):
            fluent = f"tracebot:fluent_{canister}"
            facts += [f"has_type(tracebot:{canister}, tracebot:'Canister')",
                      f"has_type({fluent}, tracebot:'StateFluent')",
                      f"triple({fluent}, tracebot:about, tracebot:{canister})",
                      f"closed(triple({fluent}, tracebot:about, _))",
                      f"triple({fluent}, tracebot:has_fluent_type, \"Free_graspable\")",
                      f"triple(tracebot:'CurrentState', tracebot:has_fluent, {fluent})"]
        facts += ["closed(triple(tracebot:'CurrentState', tracebot:has_fluent, _))",
                  f"triple(tracebot:fluent_canister_ok, tracebot:has_truth_value, {TRUE})",
                  f"triple(tracebot:fluent_canister_slow, tracebot:has_truth_value, {TRUE})",
                  f"triple(tracebot:fluent_canister_many, tracebot:has_truth_value, {TRUE})",
                  f"triple(tracebot:fluent_canister_held, tracebot:has_truth_value, {FALSE})"]
        assert http.tell("[" + ", ".join(facts) + "]").ok
        servers = [SkillServer(pick, "/pick"), SkillServer(pick, "/pick_lenient")]
        node = Node(env, "--url", service.url, f"--token={service.token}", "--skills", str(config),
                    name="tracekb_skills", namespace="/skills")
        refusals: list[Any] = []
        subscriber = rospy.Subscriber("/tracekb_skills/refused", tracekb_msg.Refusal, refusals.append)
        try:
            wait(lambda: subscriber.get_num_connections() > 0, "the ~refused topic")
            for server in servers:  # the tracer hears the results (only the node listens yet)
                wait(lambda: server.server.result_pub.get_num_connections() > 0, "the tracer's subscriptions")
            yield {"http": http, "node": node, "refusals": refusals, "servers": servers, "env": env}
        finally:
            subscriber.unregister()
            for server in servers:
                server.server.stop()
            log = node.stop()
            http.close()
        assert "Traceback" not in log and service.token not in log, log


class Client:
    """An actionlib ActionClient of one namespace; `run` sends a goal and waits for its end."""

    def __init__(self, pick: Any, namespace: str) -> None:
        self.pick = pick
        self.client = actionlib.ActionClient(namespace, pick.PickAction)
        assert self.client.wait_for_server(rospy.Duration(READY_WITHIN)), namespace
        if not namespace.endswith("_gated"):  # the tracer hears this client's goals too (not a gate's)
            wait(lambda: self.client.pub_goal.get_num_connections() >= 2, f"the tracer on {namespace}/goal")

    def send(self, object: str, force: float) -> Any:
        return self.client.send_goal(self.pick.PickGoal(object=object, force=force))

    def run(self, object: str, force: float) -> tuple[int, Any, str, str]:
        handle = self.send(object, force)
        return self.end(handle)

    @staticmethod
    def end(handle: Any) -> tuple[int, Any, str, str]:
        wait(lambda: handle.get_comm_state() == actionlib.CommState.DONE, "the goal's end")
        return (handle.get_goal_status(), handle.get_result(), handle.get_goal_status_text(),
                handle.comm_state_machine.action_goal.goal_id.id)


def actions(http: KBClient) -> list[dict[str, Any]]:
    """The actions of the tracer's episode, as GET /neems/{id} gives them."""
    [episode] = [e for e in http.neems() if e.get("label") == "skills under test"]
    return http.neem(episode["id"])["children"]


def traced(http: KBClient, object: str, ended: bool = True) -> list[dict[str, Any]]:
    """The traced actions of `object`, once there is one (ended, unless `ended` is False)."""
    def found() -> list[dict[str, Any]]:
        return [a for a in actions(http) if TB + object in {p["iri"] for p in a["participants"]}
                and (a["state"] != "running" or not ended)]

    wait(lambda: bool(found()), f"the traced action of {object}")
    return found()


def test_goals_are_traced_with_their_outcome(pick: Any, world: dict[str, Any]) -> None:
    """Goals sent straight to the robot's server are traced, not gated: succeeded with the
    result fields as outputs, aborted and rejected as failed with the status text."""
    http, client = world["http"], Client(pick, "/pick")
    state, result, text, _ = client.run("cup_1", 2.5)
    assert (state, result.grasped, text) == (GoalStatus.SUCCEEDED, True, "grasped")
    [ok] = traced(http, "cup_1")
    assert (ok["label"], ok["state"], ok["exception"]) == ("/pick", "succeeded", None)
    assert ok["inputs"] == {"force": 2.5}
    assert ok["outputs"] == {"grasped": True, "note": "holding cup_1", "status_text": "grasped"}
    assert [t["types"] for t in ok["tasks"]] and any("Grasping" in c for t in ok["tasks"] for c in t["types"]), ok
    assert ok["begin"] is not None and ok["end"] is not None and ok["begin"] <= ok["end"]
    # the same record as ep.traceable's of the same call, but for the result's outputs and the
    # configured extra type
    with http.episode("the same by ep.traceable") as ep:
        ep.traceable(task="soma:Grasping", participants=["cup_1"], name="/pick")(lambda force: None)(2.5)
    [episode] = [e for e in http.neems() if e.get("label") == "the same by ep.traceable"]
    [theirs] = http.neem(episode["id"])["children"]
    same = ("label", "state", "exception", "inputs", "performed_by")
    assert {k: ok[k] for k in same} == {k: theirs[k] for k in same}
    assert [p["iri"] for p in ok["participants"]] == [p["iri"] for p in theirs["participants"]]
    assert [t["types"] for t in ok["tasks"]] == [t["types"] for t in theirs["tasks"]]
    assert set(ok["types"]) == set(theirs["types"]) | {TB + "PlanStep"}
    # recorded through the node's own durable outbox, not one shared with the robot's programs
    assert len(list((Path(world["env"]["XDG_DATA_HOME"]) / "tracekb").glob("outbox-ros-tracekb_skills-*.sqlite"))) == 1

    assert client.run("cup_2", -1.0)[0] == GoalStatus.ABORTED
    [aborted] = traced(http, "cup_2")
    assert (aborted["state"], aborted["exception"]) == ("failed", "aborted: force must be positive")
    assert aborted["outputs"] == {"grasped": False, "note": "bad force"}

    assert client.run("cup_3", 0.0)[0] == GoalStatus.REJECTED
    [rejected] = traced(http, "cup_3")
    assert (rejected["state"], rejected["exception"]) == ("failed", "rejected: no force given")
    client.client.stop()


def test_a_preempted_goal(pick: Any, world: dict[str, Any]) -> None:
    http, client = world["http"], Client(pick, "/pick")
    handle = client.send("cup_4", 100.0)
    wait(lambda: handle.get_comm_state() == actionlib.CommState.ACTIVE, "the long goal's start")
    [running] = traced(http, "cup_4", ended=False)
    assert running["state"] == "running"
    handle.cancel()
    assert client.end(handle)[:3:2] == (GoalStatus.PREEMPTED, "stopped by the operator")
    [preempted] = traced(http, "cup_4")
    assert (preempted["state"], preempted["exception"]) == ("cancelled", "preempted: stopped by the operator")
    client.client.stop()


def test_the_gate_runs_a_feasible_goal(pick: Any, world: dict[str, Any]) -> None:
    """A goal sent to <ns>_gated whose action is feasible is forwarded to the robot's server;
    its result comes back through the gate, and it is one traced action, not two."""
    http, gated = world["http"], Client(pick, "/pick_gated")
    state, result, text, _ = gated.run("canister_ok", 3.0)
    assert (state, result.grasped, result.note, text) == (GoalStatus.SUCCEEDED, True, "holding canister_ok", "grasped")
    [ok] = traced(http, "canister_ok")
    assert (ok["state"], ok["feasibility"]["answer"], ok["feasibility"]["decision"]) == ("succeeded", "true", "ran")
    assert "Precondition:Grasping" in ok["feasibility"]["explanation"]
    assert TB + "PlanStep" in ok["types"]
    gated.client.stop()


@pytest.mark.parametrize("object, truth", [("canister_held", "false"), ("canister_unknown", "unknown")])
def test_the_gate_refuses(pick: Any, world: dict[str, Any], object: str, truth: str) -> None:
    """False is refused, and unknown under the policy refuse: the goal is rejected with the
    reason, never reaches the robot's server, is reported on ~refused and recorded as failed."""
    http, gated = world["http"], Client(pick, "/pick_gated")
    state, _, text, goal_id = gated.run(object, 3.0)
    assert state == GoalStatus.REJECTED and text.startswith("refused: is_feasible(") and f"is {truth}" in text, text
    wait(lambda: any(r.goal_id == goal_id for r in world["refusals"]), "the refusal on ~refused")
    [refusal] = [r for r in world["refusals"] if r.goal_id == goal_id]
    assert (refusal.action_ns, refusal.truth, refusal.policy, refusal.reason) == ("/pick", truth, "refuse", text)
    assert json.loads(refusal.explanation)["truth"] == truth
    [refused] = traced(http, object)
    assert (refused["iri"], refused["state"], refused["exception"]) == (refusal.action, "failed", text)
    assert (refused["feasibility"]["answer"], refused["feasibility"]["decision"]) == (truth, "refused")
    assert refused["feasibility"]["policy"] == "refuse"
    assert object not in world["servers"][0].goals  # the robot never saw it
    gated.client.stop()


def test_the_gate_warns_and_runs_an_unknown_goal(pick: Any, world: dict[str, Any]) -> None:
    http, lenient = world["http"], Client(pick, "/pick_lenient_gated")
    state, result, _, _ = lenient.run("canister_unknown", 1.0)
    assert (state, result.grasped) == (GoalStatus.SUCCEEDED, True)
    [ran] = [a for a in traced(http, "canister_unknown") if a["label"] == "/pick_lenient"]
    assert (ran["state"], ran["feasibility"]["answer"], ran["feasibility"]["decision"]) == ("succeeded", "unknown", "warned")
    assert "canister_unknown" in world["servers"][1].goals
    lenient.client.stop()


def test_a_cancel_passes_through_the_gate(pick: Any, world: dict[str, Any]) -> None:
    http, gated = world["http"], Client(pick, "/pick_gated")
    handle = gated.send("canister_slow", 100.0)
    wait(lambda: "canister_slow" in world["servers"][0].goals, "the forwarded goal at the robot's server")
    handle.cancel()
    assert gated.end(handle)[0] == GoalStatus.PREEMPTED
    [preempted] = traced(http, "canister_slow")
    assert (preempted["state"], preempted["exception"]) == ("cancelled", "preempted: stopped by the operator")
    gated.client.stop()


def test_goals_at_once_are_each_traced_once(pick: Any, world: dict[str, Any]) -> None:
    """Goals sent together, straight and through the gate, each become exactly one action."""
    http, straight, gated = world["http"], Client(pick, "/pick"), Client(pick, "/pick_gated")
    handles = [straight.send(f"many_{i}", 1.0) for i in range(6)] + [gated.send("canister_many", 1.0) for _ in range(3)]
    for handle in handles:
        assert Client.end(handle)[0] == GoalStatus.SUCCEEDED

    def counts() -> dict[str, int]:
        found: dict[str, int] = {}
        for action in actions(http):
            for participant in action["participants"]:
                if action["state"] == "succeeded":
                    found[participant["iri"]] = found.get(participant["iri"], 0) + 1
        return found

    wanted = {**{TB + f"many_{i}": 1 for i in range(6)}, TB + "canister_many": 3}
    wait(lambda: all(counts().get(k, 0) >= n for k, n in wanted.items()), "every goal traced")
    assert {k: v for k, v in counts().items() if k in wanted} == wanted
    assert sum(a["state"] == "running" for a in actions(http)) == 0  # no second, never-ended record
    straight.client.stop()
    gated.client.stop()


def test_a_goal_its_server_forgot_is_lost(pick: Any, world: dict[str, Any]) -> None:
    """The robot's server restarts while a goal runs: the new one lists no such goal, no result
    ever comes, and the tracer ends the action as failed, lost."""
    from actionlib_msgs.msg import GoalStatusArray

    http, client = world["http"], Client(pick, "/pick")
    listings: list[int] = []
    listed = rospy.Subscriber("/pick/status", GoalStatusArray,
                              lambda m: listings.append(sum(s.goal_id.id == goal_id for s in m.status_list)))
    handle = client.send("cup_lost", 100.0)
    goal_id = handle.comm_state_machine.action_goal.goal_id.id
    wait(lambda: handle.get_comm_state() == actionlib.CommState.ACTIVE, "the long goal's start")
    # The tracer, subscribed long before, has heard the server list the goal (5 lists a second)
    wait(lambda: sum(listings) >= 3, "the goal in three status lists")
    listed.unregister()
    old = world["servers"][0]
    old.server.stop()
    world["servers"][0] = SkillServer(pick, "/pick")  # a fresh server: its status list is empty
    [lost] = traced(http, "cup_lost")
    assert (lost["state"], lost["exception"]) == ("failed", "lost: the goal left the status list without a result")
    client.client.stop()


def test_a_result_that_never_comes_ends_with_the_listed_status(pick: Any, world: dict[str, Any]) -> None:
    """A server's result message can be dropped (a full publisher queue): the goal still ends,
    with the terminal status and text the status list showed.  The peer here is this test on
    the action's real topics: a goal, then status lists, and no result."""
    from actionlib_msgs.msg import GoalID, GoalStatus as Status, GoalStatusArray

    http = world["http"]
    goal_topic = rospy.Publisher("/pick_raw/goal", pick.PickActionGoal, queue_size=10)
    status_topic = rospy.Publisher("/pick_raw/status", GoalStatusArray, queue_size=10)
    try:
        wait(lambda: goal_topic.get_num_connections() > 0 and status_topic.get_num_connections() > 0,
             "the tracer on /pick_raw")
        goal_id = GoalID(stamp=rospy.Time.now(), id="raw-goal-1")
        goal_topic.publish(pick.PickActionGoal(goal_id=goal_id, goal=pick.PickGoal(object="cup_raw", force=1.0)))
        traced(http, "cup_raw", ended=False)
        done = Status(goal_id=goal_id, status=Status.SUCCEEDED, text="grasped, result lost")
        status_topic.publish(GoalStatusArray(status_list=[done]))
        status_topic.publish(GoalStatusArray(status_list=[]))  # one topic keeps its order
        [ended] = traced(http, "cup_raw")
        assert (ended["state"], ended["exception"]) == ("succeeded", None)
        assert ended["outputs"] == {"status_text": "grasped, result lost"}
    finally:
        goal_topic.unregister()
        status_topic.unregister()


def test_the_gate_while_the_service_is_away(pick: Any, tmp_path: Path) -> None:
    """The KB cannot answer: is_feasible is unknown and the policy (here run) decides, with the
    error as the explanation; the records wait in the node's outbox and reach the service once
    it is back (a data directory, so the restarted service has the rest too)."""
    env = master()
    join()
    env["PYTHONPATH"] = os.pathsep.join([str(pick.site), env.get("PYTHONPATH", "")])
    config = tmp_path / "skills.yaml"
    config.write_text("episode: offline\nactions:\n  /pick_offline:\n    type: tracekb_test_msgs/Pick\n"
                      "    task: soma:Grasping\n    participants: [object]\n    gate: run\n", encoding="utf-8")
    skill = SkillServer(pick, "/pick_offline")
    service = Server("--data", str(tmp_path / "data"), *PROCESS, admin=secrets.token_urlsafe(24)).start()
    node = Node(env, "--url", service.url, f"--token={service.token}", "--skills", str(config),
                name="tracekb_offline", namespace="/offline")
    try:
        wait(lambda: skill.server.result_pub.get_num_connections() > 0, "the tracer's subscriptions")
        gated = Client(pick, "/pick_offline_gated")
        service.stop()
        state, result, _, _ = gated.run("cup_offline", 1.0)
        assert (state, result.grasped) == (GoalStatus.SUCCEEDED, True)
        gated.client.stop()
        service.start()
        node.stop()  # the episode's end is one more record: the outbox delivers everything before it
        with KBClient(service.url, service.token, outbox=tmp_path / "test-outbox.sqlite") as http:
            [episode] = [e for e in http.neems() if e.get("label") == "offline"]
            [ran] = http.neem(episode["id"])["children"]
        assert (ran["state"], ran["feasibility"]["answer"], ran["feasibility"]["decision"]) == ("succeeded", "unknown", "ran")
        assert "error" in json.loads(ran["feasibility"]["explanation"])
    finally:
        skill.server.stop()
        node.stop()
        service.stop()


def test_a_bad_skill_file_exits_with_its_line(pick: Any, tmp_path: Path) -> None:
    env = master()
    env["PYTHONPATH"] = os.pathsep.join([str(pick.site), env.get("PYTHONPATH", "")])
    cases = [
        ("actions:\n  /pick:\n    type: tracekb_test_msgs/Pick\n    task: soma:Grasping\n    gate: never\n", 5, "gate"),
        ("actions:\n  /pick:\n    type: tracekb_test_msgs/Nope\n    task: soma:Grasping\n", 2, "no generated action"),
        ("actions:\n  /pick:\n    type: tracekb_test_msgs/Pick\n    task: soma:Grasping\n    parameters: [speed]\n",
         2, "no field 'speed'"),
        ("actions:\n  /pick: [\n", 3, "not YAML"),
    ]
    for text, line, words in cases:
        path = tmp_path / "bad.yaml"
        path.write_text(text, encoding="utf-8")
        done = subprocess.run([str(TRACEKB), "ros", "--memory", "--skills", str(path), "--name", "tracekb_bad"],
                              env=env, capture_output=True, text=True, timeout=READY_WITHIN)
        assert done.returncode == 1 and done.stderr.count("\n") == 1, done
        assert done.stderr.startswith(f"tracekb: ros: {path}:{line}: ") and words in done.stderr, done.stderr


def test_traced_into_an_embedded_store(pick: Any, tmp_path: Path) -> None:
    """Over --data the tracer tells the store it holds; its ~ask reads the actions back."""
    env = master()
    join()
    env["PYTHONPATH"] = os.pathsep.join([str(pick.site), env.get("PYTHONPATH", "")])
    config = tmp_path / "skills.yaml"
    config.write_text("actions:\n  /pick_local:\n    type: tracekb_test_msgs/Pick\n    task: soma:Grasping\n"
                      "    participants: [object]\n    parameters: [force]\n", encoding="utf-8")
    server = SkillServer(pick, "/pick_local")
    node = Node(env, "--data", str(tmp_path / "data"), "--skills", str(config), name="tracekb_local_skills",
                namespace="/local_skills")
    try:
        wait(lambda: server.server.result_pub.get_num_connections() > 0, "the tracer's subscriptions")
        client = Client(pick, "/pick_local")
        assert client.run("jar_1", 1.5)[0] == GoalStatus.SUCCEEDED
        assert client.run("jar_2", -1.0)[0] == GoalStatus.ABORTED
        client.client.stop()
        done = ("has_participant(A, tracebot:jar_1), action_succeeded(A), triple(A, rdfs:label, \"/pick_local\"), "
                "triple(A, tracebot:hasInputParameter, P), triple(P, tracebot:has_param_id, \"force\"), "
                "triple(P, dul:hasDataValue, 1.5)")
        # With the node's log: once in a parallel run the aborted goal never arrived (session 11).
        wait(lambda: node.answer(done)[0] == "true", "the succeeded goal in the store", node.process, node.log)
        failed = "has_participant(A, tracebot:jar_2), action_failed(A), triple(A, tracebot:hasException, E)"
        wait(lambda: node.answer(failed)[0] == "true", "the aborted goal in the store", node.process, node.log)
        assert [s["E"] for s in node.answer(failed)[1]] == ["aborted: force must be positive"]
    finally:
        server.server.stop()
        assert "Traceback" not in node.stop()
