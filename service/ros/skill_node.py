"""The skill tracer and gate of `tracekb ros --skills FILE` (rospy; see `skills` for the rest).

**Tracing.** For each configured action namespace the tracer subscribes to actionlib's
`<ns>/goal`, `<ns>/status` and `<ns>/result` topics: a goal is told as the start of a NEEM
action, its result as the end (the status text with it).  A goal that leaves the status list
without a result heard ends with the last status listed for it (the result message may have
been dropped from a full queue), or as failed, `"lost"`, when that was not terminal (its
server restarted under it).  The robot's action server and clients do not change, and
nothing waits on the tracer.

**Gating.** A topic can only be observed: by the time the tracer hears a goal, the robot's
server has it too, and a cancel sent after it could come after the arm has moved.  So a gated
action is served by the tracer under `<ns>_gated`, an actionlib proxy: a goal sent there is
recorded, `is_feasible` of its action is asked, and the goal is either rejected with the
refusal as its status text (published on `~refused`, recorded as failed `"refused: ..."` with
the explanation) or forwarded to the robot's server at `<ns>`, whose feedback, result and
status come back through the proxy.  A client is pointed at the gate by remapping its action
name (a launch-file line, not code).  Goals sent to `<ns>` directly are traced, not gated.
"""

from __future__ import annotations

import importlib
import json
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import actionlib
import rospy
from actionlib_msgs.msg import GoalStatus, GoalStatusArray
from tracekb_msgs.msg import Refusal

from tracekb.client import neem

from .backends import Backend, BackendError
from .skills import (
    ABORTED,
    RECALLED,
    TERMINAL,
    GoalRecord,
    Skill,
    SkillConfig,
    decide,
    feasibility_query,
    field_value,
    has_field,
    refusal_text,
)

GATE_THREADS = 4
SERVER_WAIT = 5.0  # seconds a gate waits for the robot's server before it rejects a goal
#: Results heard before their goal (ROS orders no messages across topics), and the ids of goals
#: ended (whose goal message may come after the result), kept this many at most.
EARLY_RESULTS = 1000


def action_classes(config: SkillConfig) -> dict[str, Any]:
    """Each skill's generated `...Action` class, checked against its configured fields;
    raises `ConfigError` with the skill's line."""
    classes = {}
    for skill in config.skills:
        package, name = skill.type.split("/")
        try:
            cls = getattr(importlib.import_module(f"{package}.msg"), f"{name}Action")
        except (ImportError, AttributeError):
            raise config.error(skill, f"no generated action type {skill.type} ({package}.msg.{name}Action)") from None
        action = cls()
        for key in ("participants", "parameters", "step_parameters", "results"):
            part = "result" if key == "results" else "goal"
            message = action.action_result.result if key == "results" else action.action_goal.goal
            for path in getattr(skill, key):
                if not has_field(type(message), path):
                    raise config.error(skill, f"{key}: {skill.type}'s {part} has no field {path!r}")
        classes[skill.namespace] = cls
    return classes


class SkillTracer:
    """The subscribers (and gates) of every configured action."""

    def __init__(self, backend: Backend, config: SkillConfig) -> None:
        self.backend = backend
        self.config = config
        self.classes = action_classes(config)
        self.episode = neem.mint("Episode")
        # The records and their tells (a goal's start before its end); a gate's forward holds it
        # against the goal topic's callback.
        self._lock = threading.Lock()
        self._open: dict[str, GoalRecord] = {}  # goal id: record, until its end is told
        self._early: OrderedDict[str, Any] = OrderedDict()  # goal id: result heard before the goal
        self._ended: OrderedDict[str, None] = OrderedDict()  # goal ids ended lately: a late goal message
        self.record(neem.episode_start(self.episode, config.episode, time.time()))
        self.refused = rospy.Publisher("~refused", Refusal, queue_size=100)
        self._subscribers = []
        self._gates: list[Gate] = []
        for skill in config.skills:
            cls = self.classes[skill.namespace]
            action, ns = cls(), skill.namespace
            self._subscribers += [
                rospy.Subscriber(f"{ns}/goal", type(action.action_goal), self._goal, skill, queue_size=1000),
                rospy.Subscriber(f"{ns}/result", type(action.action_result), self._result, skill, queue_size=1000),
                rospy.Subscriber(f"{ns}/status", GoalStatusArray, self._status, skill, queue_size=100),
            ]
            if skill.gate is not None:
                self._gates.append(Gate(self, skill, cls))

    def record(self, query: str) -> None:
        """One tell, delivered as ep.traceable's are (`Backend.record`); a refusal is logged,
        never raised into rospy's callback threads."""
        try:
            self.backend.record(query)
        except BackendError as exc:
            rospy.logerr("tracekb skills: a tell was refused: %s: %s", exc.type, exc.message)

    def claim(self, record: GoalRecord) -> None:
        """Hold a gate's told record for its forwarded goal id (call with `_lock` held)."""
        self._open[record.goal_id] = record

    def _goal(self, message: Any, skill: Skill) -> None:
        goal_id = message.goal_id.id
        with self._lock:
            if goal_id in self._open or goal_id in self._ended:  # a gate's, told there; or one ended already
                return
            try:
                record = GoalRecord.of_goal(skill, goal_id, message.goal, self.episode,
                                            message.goal_id.stamp.to_sec() or time.time())
            except AttributeError as exc:
                rospy.logerr("tracekb skills: %s: %s", skill.namespace, exc)
                return
            self._open[goal_id] = record
            early = self._early.pop(goal_id, None)
            self.record(record.start_query())  # under the lock: a goal's start is told before its end
        if early is not None:
            self._result(early, skill)

    def _result(self, message: Any, skill: Skill) -> None:
        goal_id, status = message.status.goal_id.id, message.status.status
        if status not in TERMINAL:
            return
        with self._lock:
            record = self._open.pop(goal_id, None)
            if record is None:
                self._early[goal_id] = message
                while len(self._early) > EARLY_RESULTS:
                    self._early.popitem(last=False)
                return
            self._end(goal_id)
            for path in skill.results:
                record.output(path, field_value(message.result, path))
            self.record(record.end_query(status, message.status.text, message.header.stamp.to_sec() or time.time()))

    def _end(self, goal_id: str) -> None:
        """Remember an ended goal's id, the last `EARLY_RESULTS` of them (call with `_lock` held)."""
        self._ended[goal_id] = None
        while len(self._ended) > EARLY_RESULTS:
            self._ended.popitem(last=False)

    def _status(self, message: Any, skill: Skill) -> None:
        """A goal that leaves the status list with no result heard (a publisher's queue dropped
        it, or the server restarted) ends with the last status listed: a terminal one, without
        the result's fields, or else lost."""
        listed = {s.goal_id.id: s for s in message.status_list}
        with self._lock:
            for goal_id, record in list(self._open.items()):
                if record.skill is not skill:
                    continue
                status = listed.get(goal_id)
                if status is not None:
                    record.last_status = (status.status, status.text)
                elif record.last_status is not None:
                    del self._open[goal_id]
                    self._end(goal_id)
                    code, text = record.last_status
                    if code not in TERMINAL:
                        code, text = -1, "the goal left the status list without a result"
                    self.record(record.end_query(code, text, time.time()))

    def shutdown(self) -> None:
        for gate in self._gates:
            gate.shutdown()
        for subscriber in self._subscribers:
            subscriber.unregister()
        self.record(neem.episode_end(self.episode, time.time()))


class Gate:
    """`<ns>_gated`: asks `is_feasible` of each goal's action, then rejects it or forwards it to `<ns>`."""

    def __init__(self, tracer: SkillTracer, skill: Skill, cls: Any) -> None:
        self.tracer, self.skill = tracer, skill
        self.policy = skill.gate or "refuse"
        self.client = actionlib.ActionClient(skill.namespace, cls)
        self._work = ThreadPoolExecutor(max_workers=GATE_THREADS, thread_name_prefix="tracekb-gate")
        self._lock = threading.Lock()
        self._forwarded: dict[str, actionlib.ClientGoalHandle] = {}
        self._cancelled: set[str] = set()
        self.server = actionlib.ActionServer(f"{skill.namespace}_gated", cls, self._accept, self._cancel,
                                             auto_start=False)
        self.server.start()

    def _accept(self, handle: actionlib.ServerGoalHandle) -> None:
        self._work.submit(self._decide, handle)

    def _decide(self, handle: actionlib.ServerGoalHandle) -> None:
        try:
            self._gate(handle)
        except Exception as exc:  # never a goal left pending; the node's log has the rest
            rospy.logerr("tracekb gate %s: %r", self.skill.namespace, exc)
            if handle.get_goal_status().status in (GoalStatus.PENDING, GoalStatus.RECALLING):
                handle.set_rejected(None, f"system_error: {exc}")

    def _gate(self, handle: actionlib.ServerGoalHandle) -> None:
        """Record the goal's action, ask is_feasible, then reject the goal or forward it."""
        tracer, skill = self.tracer, self.skill
        gated_id = handle.get_goal_id().id
        goal = handle.get_goal()
        begin = handle.get_goal_id().stamp.to_sec() or time.time()
        record = GoalRecord.of_goal(skill, gated_id, goal, tracer.episode, begin)
        tracer.record(record.start_query())
        try:
            answer = tracer.backend.ask(feasibility_query(record.action), 1, True)
            truth, explanation = answer["truth"], answer.get("explanation")
        except BackendError as exc:  # the KB cannot say: unknown, with the error as the explanation
            truth, explanation = "unknown", {"error": f"{exc.type}: {exc.message}"}
        decision = decide(truth, self.policy)
        tracer.record(record.feasibility_query(truth, self.policy, decision, explanation))
        if decision == "refused":
            tracer.record(record.refused_query(truth, self.policy, time.time()))
            reason = refusal_text(record.action, truth, self.policy)
            tracer.refused.publish(Refusal(action_ns=skill.namespace, goal_id=gated_id, action=str(record.action),
                                           truth=truth, policy=self.policy, reason=reason,
                                           explanation="" if explanation is None else json.dumps(explanation)))
            self._settled(gated_id)
            handle.set_rejected(None, reason)
            return
        with self._lock:
            cancelled = gated_id in self._cancelled
        if cancelled:
            text = "cancelled at the gate before it was forwarded"
            tracer.record(record.end_query(RECALLED, text, time.time()))
            self._settled(gated_id)
            handle.set_canceled(None, text)
            return
        if decision == "warned":
            rospy.logwarn("tracekb gate %s: %s is unknown; the goal runs (policy warn)", skill.namespace,
                          feasibility_query(record.action))
        if not self.client.wait_for_server(rospy.Duration(SERVER_WAIT)):
            text = f"the robot's action server {skill.namespace} is not up; the goal was not forwarded"
            tracer.record(record.end_query(ABORTED, text, time.time()))
            self._settled(gated_id)
            handle.set_rejected(None, text)
            return
        handle.set_accepted(f"{feasibility_query(record.action)}: {truth} ({decision})")
        with tracer._lock:  # the goal topic's callback finds the record claimed, not a new goal
            forwarded = self.client.send_goal(goal, transition_cb=lambda h: self._transition(handle, h),
                                              feedback_cb=lambda h, f: handle.publish_feedback(f))
            record.goal_id = forwarded.comm_state_machine.action_goal.goal_id.id
            tracer.claim(record)
        with self._lock:
            if forwarded.get_comm_state() != actionlib.CommState.DONE:  # else _transition has settled it
                self._forwarded[gated_id] = forwarded
            cancelled = gated_id in self._cancelled
        if cancelled:  # a cancel that came while forwarding
            forwarded.cancel()

    def _transition(self, handle: actionlib.ServerGoalHandle, forwarded: actionlib.ClientGoalHandle) -> None:
        """The robot's server's end of a forwarded goal, passed back to the gate's client."""
        if forwarded.get_comm_state() != actionlib.CommState.DONE:
            return
        status, result, text = forwarded.get_goal_status(), forwarded.get_result(), forwarded.get_goal_status_text()
        self._settled(handle.get_goal_id().id)
        if status == GoalStatus.SUCCEEDED:
            handle.set_succeeded(result, text)
        elif status in (GoalStatus.PREEMPTED, GoalStatus.RECALLED):
            handle.set_canceled(result, text)
        else:
            handle.set_aborted(result, text or TERMINAL.get(status, "lost"))

    def _settled(self, gated_id: str) -> None:
        """Forget a gated goal that has its end."""
        with self._lock:
            self._forwarded.pop(gated_id, None)
            self._cancelled.discard(gated_id)

    def _cancel(self, handle: actionlib.ServerGoalHandle) -> None:
        gated_id = handle.get_goal_id().id
        with self._lock:
            self._cancelled.add(gated_id)
            forwarded = self._forwarded.get(gated_id)
        if forwarded is not None:
            forwarded.cancel()

    def shutdown(self) -> None:
        self._work.shutdown(wait=True)
        self.server.stop()
        self.client.stop()
