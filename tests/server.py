"""A real `tracekb serve` on 127.0.0.1 for the API, client and REPL tests."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
import weakref
from pathlib import Path

import httpx

TRACEKB = Path(sys.executable).with_name("tracekb")
READY_WITHIN = 120.0  # seconds a start or a stop may take before the test calls it hung


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """`tracekb serve ARGS` on a fixed port; can be stopped and started again.

    `admin` becomes TRACEKB_ADMIN_TOKEN (`token` is the same).  stderr goes to
    a file, because a pipe nobody reads would fill and stall the server;
    `stop` returns what the server wrote there so far.
    """

    def __init__(self, *args: str, admin: str | None = None, port: int | None = None) -> None:
        self.args = args
        self.admin = self.token = admin
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.process: subprocess.Popen[bytes] | None = None
        self.log = Path(tempfile.mkstemp(prefix="tracekb-serve-", suffix=".log")[1])
        weakref.finalize(self, self.log.unlink, missing_ok=True)  # a run left thousands in /tmp

    def start(self) -> Server:
        env = {k: v for k, v in os.environ.items() if k != "TRACEKB_ADMIN_TOKEN"}
        if self.admin is not None:
            env["TRACEKB_ADMIN_TOKEN"] = self.admin
        with self.log.open("a") as err:
            self.process = subprocess.Popen([str(TRACEKB), "serve", "--port", str(self.port), *self.args],
                                            env=env, stdout=subprocess.DEVNULL, stderr=err)
        # Start-up reads the bundled ontology and rules: seconds, many more on a loaded machine.
        deadline = time.monotonic() + READY_WITHIN
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"tracekb serve exited {self.process.returncode}: {self.log.read_text()}")
            try:
                if httpx.get(self.url + "/health", timeout=1).status_code == 200:
                    return self
            except httpx.TransportError:
                time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"tracekb serve did not become ready in {READY_WITHIN:.0f} s")

    def __enter__(self) -> Server:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> str:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(READY_WITHIN)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.process = None
        return self.log.read_text()


def start(*args: str, admin: str | None = None) -> Server:
    """A started server."""
    return Server(*args, admin=admin).start()
