"""What the ROS tests share: one rosmaster per test process, `tracekb ros` as a process, polling.

rospy can join one master once per process (`rospy.init_node`), so every ROS test module
uses the same master: the first to ask starts it on a free loopback port, and it is stopped
when the process exits.  Every process runs on 127.0.0.1 with ROS_IP and ROS_HOSTNAME set to
it.  Readiness is polled with generous timeouts, never slept for.
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from server import free_port

TRACEKB = Path(sys.executable).with_name("tracekb")
ROOT = Path(__file__).resolve().parents[1]
PROCESS = ("--ontology", str(ROOT / "ontology" / "tracebot-process.ttl"),
           "--rules", str(ROOT / "rules" / "tracebot-process.swrl"))
READY_WITHIN = 120.0  # seconds; a loaded machine is slow, and nothing here depends on speed
NO_SOLUTION, WRONG_ID, QUERY_FAILED, OK = 0, 1, 2, 3

_master: dict[str, str] = {}


def wait(predicate, what: str, process: subprocess.Popen | None = None, log: Path | None = None) -> None:
    deadline = time.monotonic() + READY_WITHIN
    while time.monotonic() < deadline:
        if process is not None and process.poll() is not None:
            raise RuntimeError(f"{what} exited {process.returncode}: {log.read_text() if log else ''}")
        if predicate():
            return
        time.sleep(0.1)
    tail = f"; its log: {log.read_text()[-4000:]}" if log else ""
    raise RuntimeError(f"{what} was not ready within {READY_WITHIN:.0f} s{tail}")


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(READY_WITHIN)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def master() -> dict[str, str]:
    """The environment of this process's rosmaster (started on first use); os.environ points
    this process's rospy at it."""
    if _master:
        return dict(_master)
    import rosgraph

    home = Path(tempfile.mkdtemp(prefix="tracekb-ros-"))
    port = free_port()
    env = {**os.environ, "ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOSTNAME": "127.0.0.1", "ROS_HOME": str(home), "ROS_LOG_DIR": str(home / "log"),
           "XDG_DATA_HOME": str(home / "data")}  # a node's client outbox, not the user's
    env.pop("TRACEKB_TOKEN", None)
    os.environ.update({k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOSTNAME", "ROS_HOME", "ROS_LOG_DIR")})
    log = home / "master.log"
    with log.open("w") as out:
        process = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=out, stderr=out)

    def end() -> None:
        stop(process)
        shutil.rmtree(home, ignore_errors=True)

    atexit.register(end)
    wait(lambda: rosgraph.is_master_online(env["ROS_MASTER_URI"]), "rosmaster", process, log)
    _master.update(env)
    return dict(env)


def join() -> None:
    """This process as a ROS node, which action clients, servers and topics need (services do not)."""
    import rospy

    master()
    if not rospy.core.is_initialized():
        rospy.init_node("tracekb_test", anonymous=True, disable_signals=True, disable_rosout=True)


def registered(service: str) -> bool:
    import rospy

    try:
        rospy.wait_for_service(service, timeout=0.5)
        return True
    except rospy.ROSException:
        return False


class Node:
    """`tracekb ros ARGS` as a process, ready once its services are registered."""

    def __init__(self, env: dict[str, str], *args: str, name: str = "tracekb", namespace: str = "/rosprolog",
                 ready: tuple[str, ...] = ()) -> None:
        import rospy
        from json_prolog_msgs import srv as prolog_srv
        from tracekb_msgs import srv as tracekb_srv

        self.name, self.namespace = name, namespace
        self.log = Path(env["ROS_HOME"]) / f"{name}.log"
        with self.log.open("w") as out:
            self.process = subprocess.Popen([str(TRACEKB), "ros", "--name", name, "--namespace", namespace, *args],
                                            env=env, stdout=out, stderr=out)
        try:
            for service in (f"{namespace}/finish", f"/{name}/untell", *ready):
                wait(lambda: registered(service), f"tracekb ros ({service})", self.process, self.log)
        except BaseException:
            stop(self.process)
            raise
        self.query = rospy.ServiceProxy(f"{namespace}/query", prolog_srv.PrologQuery)
        self.next_solution = rospy.ServiceProxy(f"{namespace}/next_solution", prolog_srv.PrologNextSolution)
        self.finish = rospy.ServiceProxy(f"{namespace}/finish", prolog_srv.PrologFinish)
        self.ask = rospy.ServiceProxy(f"/{name}/ask", tracekb_srv.Ask)
        self.tell = rospy.ServiceProxy(f"/{name}/tell", tracekb_srv.Tell)
        self.untell = rospy.ServiceProxy(f"/{name}/untell", tracekb_srv.Tell)

    def solutions(self, id: str) -> list[dict]:
        """Every solution of an open query, as a rosprolog client reads them, then finish."""
        found = []
        try:
            while (reply := self.next_solution(id=id)).status == OK:
                found.append(json.loads(reply.solution))
            assert reply.status == NO_SOLUTION, reply
        finally:
            self.finish(id=id)
        return found

    def answer(self, query: str) -> tuple[str, list[dict[str, Any]]]:
        """`~ask`'s truth and solutions (HTTP API encoding)."""
        reply = self.ask(query=query, explain=False)
        assert reply.ok, reply
        return reply.truth, json.loads(reply.solutions)

    def stop(self) -> str:
        stop(self.process)
        return self.log.read_text()
