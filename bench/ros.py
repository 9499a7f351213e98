"""The ROS wing's round trips, on loopback, in one run: verify action, ask service, HTTP ask.

`python -m bench.ros [--rounds N] [--json]` starts a rosmaster on a free port, `tracekb
serve --memory` and two `tracekb ros` nodes (one over `--memory`, one over `--url` to that
service), all with the bundled process ontology and rules and one verified OpenPack step
told to each store.  It times `is_successful` of that step N times each, in turns: the
`~verify` action (actionlib's ActionClient, goal sent to result read), the `~ask` service, and
`POST /ask` with the HTTP client, and prints the p50 and p99 of each.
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


def _until(predicate: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + READY_WITHIN
    while not predicate():
        if time.monotonic() > deadline:
            raise SystemExit(f"bench.ros: {what} not ready within {READY_WITHIN:.0f} s")
        time.sleep(0.05)


def _percentiles(seconds: list[float]) -> dict[str, float]:
    ordered = sorted(seconds)
    return {"p50_ms": 1e3 * statistics.median(ordered), "p99_ms": 1e3 * ordered[int(0.99 * (len(ordered) - 1))]}


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.ros", description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=300, help="round trips of each kind (default 300)")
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
    from tracekb_msgs.msg import VerifyAction
    from tracekb_msgs.srv import Ask, Tell

    from tracekb.client import KBClient

    log = (home / "processes.log").open("w")
    processes = [subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=log, stderr=log)]
    try:
        _until(lambda: rosgraph.is_master_online(env["ROS_MASTER_URI"]), "rosmaster")
        processes.append(subprocess.Popen([str(TRACEKB), "serve", "--memory", "--port", str(http_port), *PROCESS],
                                          env=env, stdout=log, stderr=log))
        url = f"http://127.0.0.1:{http_port}"
        wait_ready(url, processes[-1])
        processes.append(subprocess.Popen([str(TRACEKB), "ros", "--memory", "--name", "bench_local",
                                           "--namespace", "/bench_local", *PROCESS], env=env, stdout=log, stderr=log))
        processes.append(subprocess.Popen([str(TRACEKB), "ros", "--url", url, f"--token={token}", "--name", "bench_url",
                                           "--namespace", "/bench_url"], env=env, stdout=log, stderr=log))
        rospy.init_node("tracekb_bench", anonymous=True, disable_signals=True, disable_rosout=True)
        http = KBClient(url, token)
        assert http.tell(STEP, "bench").ok
        runs: dict[str, Callable[[], object]] = {}
        for name in ("bench_local", "bench_url"):
            rospy.wait_for_service(f"/{name}/tell", READY_WITHIN)
            if name == "bench_local":
                assert rospy.ServiceProxy(f"/{name}/tell", Tell)(query=STEP, reason="bench").ok
            ask = rospy.ServiceProxy(f"/{name}/ask", Ask, persistent=True)
            verifier = actionlib.ActionClient(f"/{name}/verify", VerifyAction)
            assert verifier.wait_for_server(rospy.Duration(READY_WITHIN))
            runs[f"{name[6:]} verify action"] = _verify(verifier)
            runs[f"{name[6:]} ask service"] = lambda ask=ask: ask(query=QUERY, explain=False)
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
        print(json.dumps({"rounds": args.rounds, "figures": figures}, indent=2))
        return
    print(f"is_successful of one verified step, {args.rounds} round trips each, in turns")
    for name, figure in figures.items():
        print(f"  {name:<22} p50 {figure['p50_ms']:7.3f} ms   p99 {figure['p99_ms']:7.3f} ms")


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
