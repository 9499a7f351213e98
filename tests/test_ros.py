"""`tracekb ros` against a real rosmaster, with rospy clients making rosprolog round trips.

Every process runs on 127.0.0.1: the master on a free port (one per test process, see
ros_support), the nodes with ROS_IP and ROS_HOSTNAME set to it.  Readiness is polled with
generous timeouts, never slept for.
"""

from __future__ import annotations

import json
import secrets
import shutil
import subprocess
import threading
import time
from collections.abc import Iterator

import pytest
from server import Server, free_port

rospy = pytest.importorskip("rospy", reason="ROS 1 is not installed (make installs Debian's python3-rospy)")
prolog_srv = pytest.importorskip("json_prolog_msgs.srv", reason="json_prolog_msgs not generated (run make)")
tracekb_srv = pytest.importorskip("tracekb_msgs.srv", reason="tracekb_msgs not generated (run make)")
tracekb_msg = pytest.importorskip("tracekb_msgs.msg", reason="tracekb_msgs' actions not generated (run make)")
actionlib = pytest.importorskip("actionlib", reason="actionlib is not installed (make installs python3-actionlib)")
if shutil.which("rosmaster") is None:
    pytest.skip("rosmaster is not installed (make installs Debian's python3-rosmaster)", allow_module_level=True)

from actionlib_msgs.msg import GoalStatus  # noqa: E402  (after the skips: only there when ROS is)
from ros_support import (  # noqa: E402
    NO_SOLUTION,
    OK,
    PROCESS,
    QUERY_FAILED,
    READY_WITHIN,
    ROOT,
    TRACEKB,
    WRONG_ID,
    Node,
    join,
    master,
    wait as _wait,  # noqa: E402
)

TRUE, FALSE = "'true'^^xsd:boolean", "'false'^^xsd:boolean"
TB = "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#"


@pytest.fixture(scope="module")
def ros_env() -> dict[str, str]:
    """The test process's rosmaster (ros_support), on a free loopback port."""
    return master()


@pytest.fixture(scope="module")
def node(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Node]:
    """`tracekb ros --data DIR` over the process rules (a journal, so that an as_of answer's
    transaction is known), with two facts told through its own tell service."""
    data = tmp_path_factory.mktemp("ros-data") / "data"
    started = Node(ros_env, "--data", str(data), *PROCESS)
    try:
        told = started.tell(query="kb_project([triple(tracebot:a, tracebot:p, tracebot:b), "
                                  "triple(tracebot:a, tracebot:p, tracebot:c)])", reason="test facts")
        assert told.ok and told.tx > 0, told
        yield started
    finally:
        assert "Traceback" not in started.stop()


def test_one_solution_at_a_time(node: Node) -> None:
    assert node.query(mode=1, id="q1", query="triple(tracebot:a, tracebot:p, X)").ok
    first = node.next_solution(id="q1")
    second = node.next_solution(id="q1")
    assert (first.status, second.status) == (OK, OK)
    assert {json.loads(first.solution)["X"], json.loads(second.solution)["X"]} == {TB + "b", TB + "c"}
    assert node.next_solution(id="q1").status == NO_SOLUTION
    node.finish(id="q1")
    assert node.next_solution(id="q1").status == WRONG_ID


def test_all_solutions_at_the_first_call(node: Node) -> None:
    """Mode 0 computes its solutions when opened: a change told afterwards is not among them;
    mode 1 evaluates at its first next_solution, so it sees that change."""
    assert node.query(mode=0, id="all", query="triple(tracebot:m, tracebot:p, X)").ok
    assert node.query(mode=1, id="lazy", query="triple(tracebot:m, tracebot:p, X)").ok
    assert node.tell(query="kb_project(triple(tracebot:m, tracebot:p, tracebot:n))", reason="after").ok
    assert node.solutions("all") == []
    assert node.solutions("lazy") == [{"X": TB + "n"}]


def test_ground_query_has_one_empty_solution(node: Node) -> None:
    assert node.query(mode=1, id="g", query="triple(tracebot:a, tracebot:p, tracebot:b)").ok
    assert node.solutions("g") == [{}]
    assert node.query(mode=1, id="f", query="triple(tracebot:a, tracebot:p, tracebot:zzz)").ok
    assert node.solutions("f") == []


def test_bindings_in_rosprolog_encoding(node: Node) -> None:
    query = ('X = f(tracebot:a, "s", [1, 2.5], 1-2, g(_)), S = "text", N = 7, L = [tracebot:a, "b"], '
             '_Hidden = 1, U = V')
    assert node.query(mode=0, id="enc", query=query).ok
    [solution] = node.solutions("enc")
    assert solution == {
        "X": {"term": ["f", TB + "a", '"s"', [1, 2.5], {"term": ["-", 1, 2]}, {"term": ["g", "_"]}]},
        "S": '"text"', "N": 7, "L": [TB + "a", '"b"'], "U": "_", "V": "_",
    }


def test_finish_star_finishes_every_query(node: Node) -> None:
    for id in ("s1", "s2", "s3"):
        assert node.query(mode=1, id=id, query="triple(tracebot:a, tracebot:p, X)").ok
    assert node.next_solution(id="s2").status == OK
    node.finish(id="*")
    assert [node.next_solution(id=id).status for id in ("s1", "s2", "s3")] == [WRONG_ID] * 3


def test_wrong_and_duplicate_ids(node: Node) -> None:
    assert node.next_solution(id="never-opened").status == WRONG_ID
    node.finish(id="never-opened")  # as in rosprolog: finishing an unknown id is no error
    assert node.query(mode=1, id="dup", query="true").ok
    again = node.query(mode=1, id="dup", query="true")
    assert not again.ok and again.message.startswith("permission_error:"), again
    node.finish(id="dup")
    assert node.query(mode=1, id="dup", query="true").ok  # a finished id can be used again
    node.finish(id="dup")


def test_bad_queries(node: Node) -> None:
    syntax = node.query(mode=0, id="bad", query="triple(a, P")
    assert not syntax.ok and syntax.message.startswith("syntax_error:"), syntax
    assert node.next_solution(id="bad").status == WRONG_ID  # a refused query is not open
    unknown = node.query(mode=0, id="bad", query="no_such_predicate(X)")
    assert not unknown.ok and unknown.message.startswith("existence_error:"), unknown
    mode = node.query(mode=7, id="bad", query="true")
    assert not mode.ok and mode.message.startswith("domain_error:"), mode
    # One at a time, the query is evaluated at the first next_solution, so it fails there.
    assert node.query(mode=1, id="late", query="no_such_predicate(X)").ok
    failed = node.next_solution(id="late")
    assert failed.status == QUERY_FAILED and failed.solution.startswith("existence_error:"), failed
    node.finish(id="late")


def test_concurrent_ids(node: Node) -> None:
    results: dict[int, list[dict]] = {}
    errors: list[BaseException] = []

    def client(i: int) -> None:
        try:
            assert node.query(mode=i % 2, id=f"c{i}", query="triple(tracebot:a, tracebot:p, X)").ok
            results[i] = node.solutions(f"c{i}")
        except BaseException as exc:  # reported below, from the test's thread
            errors.append(exc)

    threads = [threading.Thread(target=client, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(READY_WITHIN)
    assert not errors, errors
    assert len(results) == 8
    assert all(sorted(s["X"] for s in found) == [TB + "b", TB + "c"] for found in results.values())


def test_ask_gives_the_truth_value(node: Node) -> None:
    true = node.ask(query="triple(tracebot:a, tracebot:p, X)", explain=False)
    assert true.ok and true.truth == "true" and true.explanation == ""
    assert sorted(s["X"]["@id"] for s in json.loads(true.solutions)) == [TB + "b", TB + "c"]
    unknown = node.ask(query="triple(tracebot:a, tracebot:p, tracebot:zzz)", explain=True)
    assert unknown.ok and unknown.truth == "unknown" and json.loads(unknown.solutions) == []
    assert json.loads(unknown.explanation)["truth"] == "unknown"
    bad = node.ask(query="triple(a, P", explain=False)
    assert not bad.ok and bad.message.startswith("syntax_error:")


def test_untell_with_a_reason(node: Node) -> None:
    assert node.tell(query="kb_project(triple(tracebot:u, tracebot:p, tracebot:v))", reason="to undo").ok
    untold = node.untell(query="triple(tracebot:u, tracebot:p, tracebot:v)", reason="undone")
    assert untold.ok and untold.tx > 0
    assert node.ask(query="triple(tracebot:u, tracebot:p, tracebot:v)", explain=False).truth != "true"
    refused = node.tell(query="kb_project(triple(tracebot:u, nope:p, tracebot:v))", reason="")
    assert not refused.ok and refused.message.split(":")[0].endswith("_error"), refused


def test_over_url_and_read_only(ros_env: dict[str, str], ros_client: None) -> None:
    """A node over a real `tracekb serve`: its tells reach the service; a read-only node
    (an auditor's token) asks but is refused tell and untell."""
    from tracekb.client import KBClient

    with Server("--memory", admin=secrets.token_urlsafe(24)) as server:
        with KBClient(server.url, server.token) as admin:
            auditor = admin.create_token("ros-auditor", "auditor").token
        controller = Node(ros_env, "--url", server.url, f"--token={server.token}",
                          name="tracekb_remote", namespace="/remote")
        try:
            assert controller.tell(query="kb_project(triple(tracebot:r, tracebot:p, tracebot:s))", reason="ros").ok
            with KBClient(server.url, server.token) as admin:
                assert admin.ask("triple(tracebot:r, tracebot:p, tracebot:s)").is_true
            assert controller.query(mode=1, id="r", query="triple(tracebot:r, tracebot:p, X)").ok
            assert controller.solutions("r") == [{"X": TB + "s"}]
            # The verify action over HTTP: the tx is the service's position (GET /metrics).
            told = controller.tell(query="triple(tracebot:r, tracebot:p, tracebot:v)", reason="verify")
            remote = Verifier(controller.name)
            state, result, feedback = remote(query="triple(tracebot:r, tracebot:p, tracebot:v)")
            remote.close()
            assert (state, result.truth, result.tx, feedback[-1][0]) == (GoalStatus.SUCCEEDED, "true", told.tx, "answered")
        finally:
            log = controller.stop()
        assert server.token not in log  # never a token in the log
        reader = Node(ros_env, "--url", server.url, f"--token={auditor}", "--read-only", name="tracekb_audit", namespace="/audit")
        try:
            refused = reader.tell(query="kb_project(triple(tracebot:r, tracebot:p, tracebot:t))", reason="no")
            assert not refused.ok and refused.message.startswith("permission_error:"), refused
            assert reader.ask(query="triple(tracebot:r, tracebot:p, tracebot:s)", explain=False).truth == "true"
        finally:
            reader.stop()


@pytest.fixture(scope="module")
def ros_client(ros_env: dict[str, str]) -> None:
    """This process as a ROS node, which an action client needs (services do not)."""
    join()


class Verifier:
    """A SimpleActionClient of `/<node>/verify`, and a subscriber of its feedback topic.

    rospy's SimpleActionClient drops what comes before `send_goal` has returned (its goal
    handle is not set yet): a goal answered at once, such as a bad one, would never end for
    `wait_for_result`.  So the end is polled on the goal handle, which sees everything, and
    feedback is read from the topic by goal id (ROS orders no messages across topics, so the
    last feedback may also come after the result).  Nothing here depends on speed."""

    def __init__(self, name: str) -> None:
        self.client = actionlib.SimpleActionClient(f"/{name}/verify", tracekb_msg.VerifyAction)
        self.feedback: dict[str, list[tuple[str, str, str]]] = {}
        self.subscriber = rospy.Subscriber(f"/{name}/verify/feedback", tracekb_msg.VerifyActionFeedback, self._heard)
        assert self.client.wait_for_server(rospy.Duration(READY_WITHIN)), f"no /{name}/verify"
        _wait(lambda: self.subscriber.get_num_connections() > 0, f"/{name}/verify/feedback")

    def _heard(self, message: tracekb_msg.VerifyActionFeedback) -> None:
        f = message.feedback
        self.feedback.setdefault(message.status.goal_id.id, []).append((f.stage, f.query, f.truth))

    def __call__(self, check: str = "", action: str = "", query: str = "", explain: bool = False,
                 as_of: str = "") -> tuple[int, tracekb_msg.VerifyResult, list[tuple[str, str, str]]]:
        """The goal's final state, result and feedback (stage, query, truth): both feedback
        messages of a goal that succeeded, what came of an aborted one's."""
        goal = tracekb_msg.VerifyGoal(action=action, check=check, query=query, explain=explain, as_of=as_of)
        self.client.send_goal(goal)
        handle = self.client.gh
        id = handle.comm_state_machine.action_goal.goal_id.id
        _wait(lambda: handle.get_comm_state() == actionlib.CommState.DONE, f"the verify goal {goal}")
        state = self.client.get_state()
        if state == GoalStatus.SUCCEEDED:
            _wait(lambda: len(self.feedback.get(id, ())) >= 2, "the verify feedback")
        return state, self.client.get_result(), self.feedback.get(id, [])

    def close(self) -> None:
        self.subscriber.unregister()


@pytest.fixture(scope="module")
def verifier(node: Node, ros_client: None) -> Iterator[Verifier]:
    client = Verifier(node.name)
    yield client
    client.close()


_episodes = iter(range(10**6))


def verified_step(node: Node, outcome: str) -> tuple[str, int]:
    """An OpenPack action and its verification (tests/test_process.py's `verified`), the
    verification's result told unless `outcome` is "unknown"; the action and the last tx."""
    n = next(_episodes)
    act, ver = f"tracebot:ros{n}_OpenPack", f"tracebot:ros{n}_VerifyFoilRemoved"
    told = node.tell(query=f"[has_type({act}, tracebot:'OpenPack'), has_type({ver}, tracebot:'VerifyFoilRemoved'),"
                           f" triple({act}, tracebot:isVerifiedBy, {ver}), triple({ver}, tracebot:verifies, {act}),"
                           f" closed(triple({act}, tracebot:isVerifiedBy, _))]", reason="the step")
    assert told.ok, told
    if outcome != "unknown":
        told = node.tell(query=f"triple({ver}, tracebot:hasVerificationResult, {TRUE if outcome == 'true' else FALSE})",
                         reason="the verification's report")
        assert told.ok, told
    return act, told.tx


@pytest.mark.parametrize("outcome", ["true", "false", "unknown"])
def test_verify_is_successful(node: Node, verifier: Verifier, outcome: str) -> None:
    act, tx = verified_step(node, outcome)
    state, result, feedback = verifier(check="successful", action=act, explain=True)
    assert state == GoalStatus.SUCCEEDED, result
    query = f"is_successful({act})"
    assert (result.truth, result.query, result.tx, result.message) == (outcome, query, tx, "")
    explanation = json.loads(result.explanation)
    assert explanation["truth"] == outcome
    assert "Success:OpenPack" in {item.get("rule") for item in explanation["because"]}, explanation
    assert feedback == [("asking", query, ""), ("answered", query, outcome)]
    # The same check of a full IRI, without an explanation.
    state, plain, _ = verifier(check="successful", action=act.replace("tracebot:", TB))
    assert (state, plain.truth, plain.explanation, plain.tx) == (GoalStatus.SUCCEEDED, outcome, "", tx)


def test_verify_goals_at_once(node: Node, verifier: Verifier) -> None:
    """Goals sent together all end, each with its own answer (none is cancelled for another)."""
    steps = [(outcome, verified_step(node, outcome)[0]) for outcome in ["true", "false", "unknown"] * 3]
    client = actionlib.ActionClient(f"/{node.name}/verify", tracekb_msg.VerifyAction)
    assert client.wait_for_server(rospy.Duration(READY_WITHIN))
    handles = [client.send_goal(tracekb_msg.VerifyGoal(check="successful", action=act)) for _, act in steps]
    _wait(lambda: all(h.get_comm_state() == actionlib.CommState.DONE for h in handles), "goals sent at once")
    assert [h.get_goal_status() for h in handles] == [GoalStatus.SUCCEEDED] * len(steps)
    assert [h.get_result().truth for h in handles] == [outcome for outcome, _ in steps]
    client.stop()


def test_verify_a_free_query(node: Node, verifier: Verifier) -> None:
    tx = node.tell(query="triple(tracebot:fq, tracebot:p, tracebot:o)", reason="free").tx
    state, result, feedback = verifier(query="triple(tracebot:fq, tracebot:p, X)")
    assert (state, result.truth, result.tx) == (GoalStatus.SUCCEEDED, "true", tx)
    assert [stage for stage, _, _ in feedback] == ["asking", "answered"]
    state, result, _ = verifier(query="triple(tracebot:fq, tracebot:p, tracebot:zzz)")
    assert (state, result.truth) == (GoalStatus.SUCCEEDED, "unknown")


@pytest.mark.parametrize("goal, error", [
    ({"check": "clean", "action": "tracebot:x"}, "domain_error"),
    ({"check": "successful", "action": "tracebot:x", "as_of": "yesterday"}, "domain_error"),
    ({"check": "successful", "action": "tracebot:x", "as_of": "2026-12-16T10:00:00"}, "domain_error"),
    ({"check": "successful", "action": "x), true, (y"}, "domain_error"),
    ({"check": "successful"}, "domain_error"),
    ({"check": "successful", "action": "tracebot:x", "query": "true"}, "domain_error"),
    ({}, "domain_error"),
    ({"query": "triple(a, P"}, "syntax_error"),
    ({"query": "no_such_predicate(X)"}, "existence_error"),
    ({"check": "feasible", "action": "nope:x"}, "existence_error"),
])
def test_verify_a_bad_goal_is_aborted(verifier: Verifier, goal: dict, error: str) -> None:
    state, result, _ = verifier(**goal)
    assert state == GoalStatus.ABORTED, result
    assert result.message.startswith(f"{error}: ") and "Traceback" not in result.message, result
    assert verifier.client.get_goal_status_text() == result.message


def test_verify_as_of_before_the_report(node: Node, verifier: Verifier) -> None:
    act, before = verified_step(node, "unknown")
    moment = time.time()
    while time.time() <= moment:  # the report's transaction time is after the moment
        time.sleep(0.001)
    ver = act.replace("OpenPack", "VerifyFoilRemoved")
    assert node.tell(query=f"triple({ver}, tracebot:hasVerificationResult, {TRUE})", reason="report").ok
    _, now, _ = verifier(check="successful", action=act)
    _, then, _ = verifier(check="successful", action=act, as_of=repr(moment))
    assert (now.truth, then.truth) == ("true", "unknown")
    # now: the newest position, the report's; then: the last transaction at or before the moment
    assert (then.tx, now.tx) == (before, before + 1)


def test_verify_as_of_over_memory_has_no_position(ros_env: dict[str, str], ros_client: None) -> None:
    """An in-memory store keeps no journal: an as_of answer's transaction is not known, -1."""
    memory = Node(ros_env, "--memory", name="tracekb_memory", namespace="/memory")
    try:
        tx = memory.tell(query="triple(tracebot:mm, tracebot:p, tracebot:o)", reason="m").tx
        remote = Verifier(memory.name)
        _, now, _ = remote(query="triple(tracebot:mm, tracebot:p, tracebot:o)")
        _, then, _ = remote(query="triple(tracebot:mm, tracebot:p, tracebot:o)", as_of=repr(time.time()))
        remote.close()
        assert (now.truth, now.tx, then.truth, then.tx) == ("true", tx, "true", -1)
    finally:
        memory.stop()


def test_a_query_past_its_time_limit_fails_and_others_carry_on(ros_env: dict[str, str]) -> None:
    """A query that runs into the time limit fails with its error type, in either mode; the
    ids open beside it still give their solutions, and the node goes on serving."""
    slow = "between(1, inf, X), X < 0"
    limited = Node(ros_env, "--memory", "--time-limit", "1", name="tracekb_limited", namespace="/limited")
    try:
        assert limited.tell(query="triple(tracebot:t, tracebot:p, tracebot:u)", reason="t").ok
        for id in ("before", "slow", "after"):
            assert limited.query(mode=1, id=id, query=slow if id == "slow" else "triple(tracebot:t, tracebot:p, X)").ok
        assert limited.next_solution(id="before").status == OK
        failed = limited.next_solution(id="slow")
        assert failed.status == QUERY_FAILED and failed.solution.startswith("time_limit_exceeded:"), failed
        assert limited.next_solution(id="slow").status == QUERY_FAILED  # the id stays failed until finished
        assert limited.next_solution(id="before").status == NO_SOLUTION
        assert limited.solutions("after") == [{"X": TB + "u"}]
        limited.finish(id="slow")
        all_at_once = limited.query(mode=0, id="slow0", query=slow)
        assert not all_at_once.ok and all_at_once.message.startswith("time_limit_exceeded:"), all_at_once
        assert limited.next_solution(id="slow0").status == WRONG_ID
        assert limited.query(mode=0, id="again", query="triple(tracebot:t, tracebot:p, X)").ok
        assert limited.solutions("again") == [{"X": TB + "u"}]
    finally:
        assert "Traceback" not in limited.stop()


def test_command_line_errors(ros_env: dict[str, str]) -> None:
    env = {k: v for k, v in ros_env.items() if k != "ROS_MASTER_URI"}
    unset = subprocess.run([str(TRACEKB), "ros", "--memory"], env=env, capture_output=True, text=True,
                           timeout=READY_WITHIN)
    assert unset.returncode == 2 and unset.stderr.count("\n") == 1 and "ROS_MASTER_URI" in unset.stderr
    nobody = {**env, "ROS_MASTER_URI": f"http://127.0.0.1:{free_port()}"}
    absent = subprocess.run([str(TRACEKB), "ros", "--memory"], env=nobody, capture_output=True, text=True,
                            timeout=READY_WITHIN)
    assert absent.returncode == 1 and absent.stderr.count("\n") == 1 and "no ROS master" in absent.stderr
    invalid = subprocess.run([str(TRACEKB), "ros", "--memory"], env={**env, "ROS_MASTER_URI": "localhost"},
                             capture_output=True, text=True, timeout=READY_WITHIN)
    assert invalid.returncode == 2 and invalid.stderr.count("\n") == 1 and "not an http" in invalid.stderr
    tokenless = subprocess.run([str(TRACEKB), "ros", "--url", "http://127.0.0.1:1"], env=ros_env,
                               capture_output=True, text=True, timeout=READY_WITHIN)
    assert tokenless.returncode == 2 and "--token" in tokenless.stderr
    for args, words in ((["--memory", "--tactile", "clamp"], "--tactile needs --url"),
                        (["--memory", "--read-only", "--skills", "x.yaml"], "--read-only"),
                        (["--url", "http://127.0.0.1:1", "--token=t", "--tactile", "clamp", "--piezo-rate", "0"],
                         "--piezo-rate")):
        refused = subprocess.run([str(TRACEKB), "ros", *args], env=ros_env, capture_output=True, text=True,
                                 timeout=READY_WITHIN)
        assert refused.returncode == 2 and refused.stderr.count("\n") == 1 and words in refused.stderr, refused
    missing = subprocess.run([str(TRACEKB), "ros", "--memory", "--skills", "/nonexistent/skills.yaml"], env=ros_env,
                             capture_output=True, text=True, timeout=READY_WITHIN)
    assert missing.returncode == 1 and missing.stderr.count("\n") == 1 and "cannot read it" in missing.stderr


def test_message_classes_come_from_the_sources() -> None:
    """Every .msg in interfaces/ has its genpy class, whose definition text is the file's, and
    no generated module is kept in the repository (definitions are sources)."""
    import importlib

    interfaces = ROOT / "service" / "ros" / "interfaces"
    sources = sorted(interfaces.glob("*/msg/*.msg"))
    assert len(sources) >= 5
    for source in sources:
        cls = getattr(importlib.import_module(f"{source.parts[-3]}.msg"), source.stem)
        assert cls._full_text.strip() == source.read_text(encoding="utf-8").strip(), source
        assert cls._type == f"{source.parts[-3]}/{source.stem}"
    assert not list(interfaces.rglob("*.py"))


def test_a_node_on_a_postgresql_store(ros_env: dict[str, str], tmp_path, pg_url: str) -> None:
    """`tracekb ros --data DIR --store URL`: what its tell service tells is journaled in
    PostgreSQL, so a later `tracekb ask` on the same store sees it."""
    data = tmp_path / "data"
    started = Node(ros_env, "--data", str(data), "--store", pg_url, *PROCESS, name="tracekb_pg")
    try:
        told = started.tell(query="kb_project(triple(tracebot:pg, tracebot:p, tracebot:q))", reason="on postgresql")
        assert told.ok and told.tx > 0, told
    finally:
        assert "Traceback" not in started.stop()
    assert not (data / "journal.sqlite").exists()
    asked = subprocess.run([str(TRACEKB), "ask", "triple(tracebot:pg, tracebot:p, tracebot:q)", "--data", str(data),
                            "--store", pg_url], capture_output=True, text=True, timeout=120)
    assert '"truth": "true"' in asked.stdout, asked.stdout + asked.stderr


def test_a_node_over_url_refuses_a_store(ros_env: dict[str, str]) -> None:
    result = subprocess.run([str(TRACEKB), "ros", "--url", "http://127.0.0.1:1", "--token", "t",
                             "--store", "postgresql://nobody@127.0.0.1:1/none"],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "belongs to the service" in result.stderr, result.stderr
