"""The ROS 1 node: rosprolog's services, and TraceKB's ask/tell/untell, over a backend.

With `skill_node` and `tactile_node`, the only modules here that import rospy.
`<namespace>/query`, `/next_solution` and `/finish` have KnowRob's json_prolog_msgs types,
so an unchanged rosprolog client works;
`~ask` adds the truth value, `~tell` and `~untell` change the store with a reason, and the
`~verify` action (actionlib) answers a check with the transaction it was read at: private
names, `/tracekb/ask` etc. for the default node name, so that several nodes can share a master.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import actionlib
import rospy
from json_prolog_msgs import srv as prolog_srv
from tracekb_msgs import msg as tracekb_msg, srv as tracekb_srv

from .backends import Backend, BackendError
from .queries import Queries, answer_json
from .skill_node import SkillTracer, action_classes
from .skills import SkillConfig
from .verify import verify

VERIFY_THREADS = 4


class Node:
    """The services of one `tracekb ros` process."""

    def __init__(self, backend: Backend, namespace: str, limit: int, read_only: bool = False) -> None:
        self.backend = backend
        self.read_only = read_only
        self.queries = Queries(backend, limit)
        self.limit = limit
        ns = namespace.rstrip("/")
        self.services = [
            rospy.Service(f"{ns}/query", prolog_srv.PrologQuery, self._query),
            rospy.Service(f"{ns}/next_solution", prolog_srv.PrologNextSolution, self._next_solution),
            rospy.Service(f"{ns}/finish", prolog_srv.PrologFinish, self._finish),
            rospy.Service("~ask", tracekb_srv.Ask, self._ask),
            rospy.Service("~tell", tracekb_srv.Tell, lambda r: self._change(backend.tell, r)),
            rospy.Service("~untell", tracekb_srv.Tell, lambda r: self._change(backend.untell, r)),
        ]
        # Goals run on a few threads, so that several clients verify at once (SimpleActionServer
        # runs one and cancels all but one waiting); a local store answers one at a time anyway.
        self._goals = ThreadPoolExecutor(max_workers=VERIFY_THREADS, thread_name_prefix="tracekb-verify")
        self.verifier = actionlib.ActionServer("~verify", tracekb_msg.VerifyAction, self._accept, auto_start=False)
        self.verifier.start()

    def _accept(self, handle: actionlib.ServerGoalHandle) -> None:
        handle.set_accepted()
        self._goals.submit(self._verify, handle)

    def _verify(self, handle: actionlib.ServerGoalHandle) -> None:
        """A goal to its end: succeeded with the verdict, or aborted with "<type>: <text>"."""
        goal: tracekb_msg.VerifyGoal = handle.get_goal()

        def feedback(stage: str, query: str, truth: str) -> None:
            handle.publish_feedback(tracekb_msg.VerifyFeedback(stage=stage, query=query, truth=truth))

        try:
            verdict = verify(self.backend, goal.action, goal.check, goal.query, goal.explain, goal.as_of,
                             self.limit, feedback)
        except BackendError as exc:
            message = f"{exc.type}: {exc.message}"
            handle.set_aborted(tracekb_msg.VerifyResult(message=message), message)
            return
        except Exception as exc:  # never a goal left active; the node's log has the rest
            rospy.logerr("tracekb verify: %r", exc)
            handle.set_aborted(tracekb_msg.VerifyResult(message=f"system_error: {exc}"), f"system_error: {exc}")
            return
        handle.set_succeeded(tracekb_msg.VerifyResult(truth=verdict.truth, explanation=verdict.explanation,
                                                      tx=verdict.tx, query=verdict.query))

    def _query(self, request: prolog_srv.PrologQueryRequest) -> prolog_srv.PrologQueryResponse:
        ok, message = self.queries.query(request.mode, request.id, request.query)
        return prolog_srv.PrologQueryResponse(ok=ok, message=message)

    def _next_solution(self, request: prolog_srv.PrologNextSolutionRequest) -> prolog_srv.PrologNextSolutionResponse:
        status, solution = self.queries.next_solution(request.id)
        return prolog_srv.PrologNextSolutionResponse(status=status, solution=solution)

    def _finish(self, request: prolog_srv.PrologFinishRequest) -> prolog_srv.PrologFinishResponse:
        self.queries.finish(request.id)
        return prolog_srv.PrologFinishResponse()

    def _ask(self, request: tracekb_srv.AskRequest) -> tracekb_srv.AskResponse:
        try:
            truth, solutions, explanation = answer_json(self.backend.ask(request.query, self.limit, request.explain))
        except BackendError as exc:
            return tracekb_srv.AskResponse(ok=False, message=f"{exc.type}: {exc.message}")
        return tracekb_srv.AskResponse(ok=True, truth=truth, solutions=solutions, explanation=explanation)

    def _change(self, change: Callable[[str, str | None], dict[str, Any]], request: tracekb_srv.TellRequest) -> tracekb_srv.TellResponse:
        if self.read_only:  # refused here, whatever the token's role would allow
            return tracekb_srv.TellResponse(ok=False, message="permission_error: this node is read-only (--read-only)")
        try:
            result = change(request.query, request.reason or None)
        except BackendError as exc:
            return tracekb_srv.TellResponse(ok=False, message=f"{exc.type}: {exc.message}")
        return tracekb_srv.TellResponse(ok=True, tx=result["tx"],
                                        bindings=json.dumps(result.get("bindings", {}), ensure_ascii=False))

    def shutdown(self) -> None:
        for service in self.services:
            service.shutdown()
        self._goals.shutdown(wait=True)
        self.verifier.stop()


@dataclass(frozen=True)
class TactileOptions:
    """`--tactile DETECTOR --sensor ID... [--piezo-rate HZ]`: the bridge of `tactile_node`."""

    detector: str
    sensors: tuple[str, ...]
    piezo_rate_hz: float
    episode: str = "ros tactile"


def run(backend: Backend, namespace: str, limit: int, read_only: bool = False, name: str = "tracekb",
        skills: SkillConfig | None = None, tactile: TactileOptions | None = None) -> int:
    """Registers with the ROS master of ROS_MASTER_URI and serves until shut down (SIGINT, SIGTERM).

    With `skills`, also traces (and gates) the configured actions; with `tactile`, bridges the
    sensor's topics (over a `RemoteBackend`'s client).  Raises `ConfigError` for a skill whose
    type or fields are not there, before registering."""
    if skills is not None:
        action_classes(skills)
    # disable_signals=False: rospy's own handlers end rospy.spin() on SIGINT and SIGTERM.
    rospy.init_node(name, anonymous=False, disable_rosout=True)
    node = Node(backend, namespace, limit, read_only)
    parts: list[Any] = [node]
    if skills is not None:
        parts.append(SkillTracer(backend, skills))
    if tactile is not None:
        from .tactile_node import TactileBridge

        client = backend.client  # type: ignore[attr-defined]  # a RemoteBackend's (the command line checks)
        parts.append(TactileBridge(client, tactile.detector, list(tactile.sensors), tactile.episode,
                                   tactile.piezo_rate_hz))
    def shutdown() -> None:
        for part in reversed(parts):
            part.shutdown()

    # A client shutdown hook runs before rospy closes its topics: the action server's status
    # timer must stop first, or it publishes to a closed topic (a traceback in the log).
    rospy.on_shutdown(shutdown)
    extra = (" and traces " + ", ".join(s.namespace for s in skills.skills) if skills is not None else "") + (
        f" and bridges {rospy.resolve_name('~tactile')}" if tactile is not None else "")
    print(f"tracekb ros: serving {namespace.rstrip('/')}/query, /next_solution, /finish and "
          f"{rospy.resolve_name('~ask')}, ~tell, ~untell and the ~verify action{extra}", flush=True)
    rospy.spin()
    return 0
