"""The ROS wing on loopback, in one run: round trips, and skill goals traced per second.

`python -m bench.ros [--rounds N] [--goals M] [--json]` starts a rosmaster on a free port,
`tracekb serve --memory` and two `tracekb ros` nodes (one over `--memory`, one over `--url` to
that service), all with the bundled process ontology and rules and one verified OpenPack step
told to each store.

Round trips: `is_successful` of that step, N times each, in turns: the `~verify` action
(actionlib's ActionClient, goal sent to result read), the `~ask` service, a rosprolog round
trip (`query` mode 1, `next_solution`, `finish`: what KnowRob's rosprolog client makes for
one solution), and `POST /ask` with the HTTP client; the p50 and p99 of each.

Traced actions: both nodes also trace a skill (`tests/ros_interfaces`' Pick, generated with
genpy into a temporary directory) whose actionlib server, in this process, succeeds each goal
at once.  M goals are sent at once to each node's action in turn; the rate is M over the time
from the first send until the node's store holds all M as succeeded NEEM actions.  Beside
them: M `ep.traceable` calls of a function doing nothing, through the HTTP client (its
outbox), the way robot code in Python records the same actions.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bench.http import free_port, wait_ready

TRACEKB = Path(sys.executable).with_name("tracekb")
ROOT = Path(__file__).resolve().parents[1]
PROCESS = ["--ontology", str(ROOT / "ontology" / "tracebot-process.ttl"),
           "--rules", str(ROOT / "rules" / "tracebot-process.swrl")]
ACT, VER = "tracebot:bench_OpenPack", "tracebot:bench_VerifyFoilRemoved"
STEP = (f"[has_type({ACT}, tracebot:'OpenPack'), has_type({VER}, tracebot:'VerifyFoilRemoved'),"
        f" triple({ACT}, tracebot:isVerifiedBy, {VER}), triple({VER}, tracebot:verifies, {ACT}),"
        f" closed(triple({ACT}, tracebot:isVerifiedBy, _)), triple({VER}, tracebot:hasVerificationResult, 'true'^^xsd:boolean)]")
QUERY = f"is_successful({ACT})"
READY_WITHIN = 120.0


def _until(predicate: Callable[[], bool], what: str, poll: float = 0.05) -> None:
    deadline = time.monotonic() + READY_WITHIN
    while not predicate():
        if time.monotonic() > deadline:
            raise SystemExit(f"bench.ros: {what} not ready within {READY_WITHIN:.0f} s")
        time.sleep(poll)


def _percentiles(seconds: list[float]) -> dict[str, float]:
    ordered = sorted(seconds)
    return {"p50_ms": 1e3 * statistics.median(ordered), "p99_ms": 1e3 * ordered[int(0.99 * (len(ordered) - 1))]}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.ros", description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=300, help="round trips of each kind (default 300)")
    parser.add_argument("--goals", type=int, default=200, help="skill goals sent at once to each tracer (default 200)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    home = Path(tempfile.mkdtemp(prefix="tracekb-bench-ros-"))
    port, http_port, token = free_port(), free_port(), secrets.token_urlsafe(24)
    env = {**os.environ, "ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOSTNAME": "127.0.0.1", "ROS_HOME": str(home), "ROS_LOG_DIR": str(home / "log"),
           "TRACEKB_ADMIN_TOKEN": token}
    os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOSTNAME", "ROS_HOME", "ROS_LOG_DIR")})
    import actionlib
    import rosgraph
    import rospy
    from json_prolog_msgs.srv import PrologFinish, PrologNextSolution, PrologQuery
    from tracekb_msgs.msg import VerifyAction
    from tracekb_msgs.srv import Ask, Tell

    from tracekb.client import KBClient
    from tracekb.service.ros import install

    install.generate(home / "msgs", ROOT / "tests" / "ros_interfaces", ["tracekb_test_msgs"])
    sys.path.insert(0, str(home / "msgs"))
    env["PYTHONPATH"] = os.pathsep.join([str(home / "msgs"), env.get("PYTHONPATH", "")])
    env["XDG_DATA_HOME"] = str(home / "data")  # the --url node's outbox
    skills = home / "skills.yaml"

    log = (home / "processes.log").open("w")
    processes = [subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=log, stderr=log)]
    try:
        _until(lambda: rosgraph.is_master_online(env["ROS_MASTER_URI"]), "rosmaster")
        processes.append(subprocess.Popen([str(TRACEKB), "serve", "--memory", "--port", str(http_port), *PROCESS],
                                          env=env, stdout=log, stderr=log))
        url = f"http://127.0.0.1:{http_port}"
        wait_ready(url, processes[-1])
        sources = {"bench_local": ["--memory", *PROCESS], "bench_url": ["--url", url, f"--token={token}"]}
        for name, source in sources.items():
            skills.with_name(f"{name}.yaml").write_text(
                f"episode: {name}\nactions:\n  /{name}_pick:\n    type: tracekb_test_msgs/Pick\n"
                "    task: soma:Grasping\n    participants: [object]\n    parameters: [force]\n", encoding="utf-8")
            processes.append(subprocess.Popen([str(TRACEKB), "ros", *source, "--name", name, "--namespace", f"/{name}",
                                               "--skills", str(skills.with_name(f"{name}.yaml"))],
                                              env=env, stdout=log, stderr=log))
        rospy.init_node("tracekb_bench", anonymous=True, disable_signals=True, disable_rosout=True)
        http = KBClient(url, token, outbox=home / "bench-outbox.sqlite")
        assert http.tell(STEP, "bench").ok
        runs: dict[str, Callable[[], object]] = {}
        asks: dict[str, Callable[[str, int], list[object]]] = {}
        for name in ("bench_local", "bench_url"):
            rospy.wait_for_service(f"/{name}/tell", READY_WITHIN)
            if name == "bench_local":
                assert rospy.ServiceProxy(f"/{name}/tell", Tell)(query=STEP, reason="bench").ok
            ask = rospy.ServiceProxy(f"/{name}/ask", Ask, persistent=True)
            verifier = actionlib.ActionClient(f"/{name}/verify", VerifyAction)
            assert verifier.wait_for_server(rospy.Duration(READY_WITHIN))
            runs[f"{name[6:]} verify action"] = _verify(verifier)
            runs[f"{name[6:]} ask service"] = lambda ask=ask: ask(query=QUERY, explain=False)
            runs[f"{name[6:]} rosprolog round trip"] = _rosprolog(
                rospy.ServiceProxy(f"/{name}/query", PrologQuery, persistent=True),
                rospy.ServiceProxy(f"/{name}/next_solution", PrologNextSolution, persistent=True),
                rospy.ServiceProxy(f"/{name}/finish", PrologFinish, persistent=True))
            asks[name] = lambda query, limit, ask=ask: json.loads(ask(query=query, explain=False).solutions)
        runs["HTTP POST /ask"] = lambda: http.ask(QUERY)
        for run in runs.values():  # warm up, and check every way gives the same truth
            assert run().truth == "true", run
        times: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(args.rounds):  # in turns, so that the machine's drift meets them alike
            for name, run in runs.items():
                start = time.perf_counter()
                run()
                times[name].append(time.perf_counter() - start)
        figures = {name: _percentiles(seconds) for name, seconds in times.items()}
        traced = {f"{name[6:]} tracer ({'--memory' if name == 'bench_local' else '--url, outbox'})":
                  _trace_rate(name, args.goals, asks[name]) for name in ("bench_local", "bench_url")}
        traced["ep.traceable over HTTP"] = _traceable_rate(http, args.goals)
        http.close()
    finally:
        for process in reversed(processes):
            process.terminate()
            try:
                process.wait(READY_WITHIN)
            except subprocess.TimeoutExpired:
                process.kill()
        log.close()
        shutil.rmtree(home, ignore_errors=True)
    if args.json:
        print(json.dumps({"rounds": args.rounds, "figures": figures, "goals": args.goals, "traced": traced}, indent=2))
        return
    print(f"is_successful of one verified step, {args.rounds} round trips each, in turns")
    for name, figure in figures.items():
        print(f"  {name:<28} p50 {figure['p50_ms']:7.3f} ms   p99 {figure['p99_ms']:7.3f} ms")
    print(f"skill goals traced: {args.goals} sent at once to a server that succeeds each at once")
    for name, figure in traced.items():
        print(f"  {name:<28} {figure['per_second']:8.1f} actions/s   (all recorded {figure['seconds']:.2f} s "
              f"after the first send)")


def _rosprolog(query: Callable[..., object], next_solution: Callable[..., object],
               finish: Callable[..., object]) -> Callable[[], object]:
    """One solution as rosprolog's client gets it: open (mode 1), next_solution, finish."""
    class Truth:  # the warm-up's check reads .truth
        truth = "true"

    def run() -> object:
        assert query(mode=1, id="bench", query=QUERY).ok
        reply = next_solution(id="bench")
        finish(id="bench")
        assert reply.status == 3, reply  # OK: the ground query's one empty solution
        return Truth

    return run


def _trace_rate(name: str, goals: int, ask: Callable[[str, int], list[object]]) -> dict[str, float]:
    """`goals` goals sent at once to `/<name>_pick`; how fast the tracer records them all."""
    import actionlib
    import rospy
    from tracekb_test_msgs.msg import PickAction, PickGoal, PickResult

    namespace = f"/{name}_pick"
    # actionlib's publishers keep 10 (client) and 50 (server) messages by default and drop the
    # rest: room for the whole burst, so that no goal or result is lost on the way.
    rospy.set_param("actionlib_client_pub_queue_size", 2 * goals)
    rospy.set_param("actionlib_server_pub_queue_size", 2 * goals)

    def accept(handle: actionlib.ServerGoalHandle) -> None:
        handle.set_accepted()
        handle.set_succeeded(PickResult(grasped=True), "grasped")

    server = actionlib.ActionServer(namespace, PickAction, accept, auto_start=False)
    server.start()
    client = actionlib.ActionClient(namespace, PickAction)
    assert client.wait_for_server(rospy.Duration(READY_WITHIN))
    _until(lambda: client.pub_goal.get_num_connections() >= 2, f"the tracer of {namespace}")  # server and tracer
    query = f'triple(A, rdfs:label, "{namespace}"), action_succeeded(A)'
    start = time.perf_counter()
    handles = [client.send_goal(PickGoal(object=f"part_{i}", force=1.0)) for i in range(goals)]
    _until(lambda: len(ask(query, goals)) >= goals, f"{goals} traced goals of {namespace}", poll=0.02)
    seconds = time.perf_counter() - start
    assert all(h.get_comm_state() == actionlib.CommState.DONE for h in handles)
    client.stop()
    server.stop()
    return {"seconds": seconds, "per_second": goals / seconds}


def _traceable_rate(http: object, goals: int) -> dict[str, float]:
    """`goals` calls of a traced function doing nothing, one after another (two tells each)."""
    with http.episode("bench traceable") as ep:  # type: ignore[attr-defined]
        @ep.traceable(task="soma:Grasping", participants=["part"])
        def grasp(force: float) -> None:
            return None

        start = time.perf_counter()
        for _ in range(goals):
            grasp(1.0)
        seconds = time.perf_counter() - start
    return {"seconds": seconds, "per_second": goals / seconds}


def _verify(client: object) -> Callable[[], object]:
    """One goal, sent to result read.  Through actionlib's ActionClient, whose callbacks get
    their goal handle: rospy's SimpleActionClient misses a result that comes before its
    send_goal returns, and polling for it would cost this 2-core machine CPU."""
    import actionlib
    from tracekb_msgs.msg import VerifyGoal

    goal = VerifyGoal(check="successful", action=ACT)

    def run() -> object:
        done = threading.Event()

        def transition(handle: actionlib.ClientGoalHandle) -> None:
            if handle.get_comm_state() == actionlib.CommState.DONE:
                done.set()

        handle = client.send_goal(goal, transition_cb=transition)
        if not done.wait(READY_WITHIN):
            raise SystemExit("bench.ros: a verify goal did not end")
        return handle.get_result()

    return run


if __name__ == "__main__":
    main()
