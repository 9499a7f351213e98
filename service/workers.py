"""`tracekb serve --workers N`: N processes on one port, one writer and N-1 read replicas.

The parent loads no Prolog.  It reserves the port (a socket bound with SO_REUSEPORT that does
not listen, so no other program takes the port while a worker restarts, and connections only
reach workers that listen), makes a private directory (mode 0700) for the writer's socket and
the published journal position (`service.worker_roles`), and starts the workers as fresh
processes, each `service.server.serve` with its `Worker`: worker 0, the writer, first (it
loads the ontologies and rules, which the readers then replay from its journal), then the
readers.  Each worker binds its own listening socket on the port, and the kernel spreads new
connections over them by their address hash.

A worker that exits is started again, after 0.5 s, doubling to at most 5 s while it keeps
exiting before it is ready.  While the writer is down its socket is gone: connections reach
the readers, which answer asks and give tells 503 (nothing acknowledged is lost: the journal
committed it before the acknowledgement).  SIGTERM or SIGINT stops the readers, then the
writer (which signs the final checkpoint), and the parent exits 0 when the writer did.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any

from prometheus_client import multiprocess

from . import worker_roles

#: Seconds a worker has to stop at shutdown before it is killed (the writer closes the store).
STOP_WITHIN = 120.0
_CHILD = "from tracekb.service.workers import child_main; child_main()"


def serve_workers(count: int, options: dict[str, Any]) -> int:
    """Runs `count` workers of `service.server.serve(**options)` until SIGTERM or SIGINT; the exit code."""
    host, port = options["host"], options["port"]
    reserved = _reserve(host, port)
    channel = Path(tempfile.mkdtemp(prefix="tracekb-workers-"))
    worker_roles.Position.create(channel / worker_roles.POSITION_FILE)
    (channel / "metrics").mkdir()  # every worker's metrics, summed by any (service.metrics)
    stop = threading.Event()

    def stopping(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, stopping) for sig in (signal.SIGINT, signal.SIGTERM)}
    pool = [_Worker(index, channel, options) for index in range(count)]
    try:
        if _start(pool, stop):
            print(f"tracekb: {count} workers serving on http://{host}:{port} (worker 0 writes, the others "
                  f"read its journal)", file=sys.stderr, flush=True)
            while not stop.is_set():
                for worker in pool:
                    worker.tend()
                stop.wait(0.1)
        elif not stop.is_set():
            return 1
    finally:
        for worker in reversed(pool):  # the readers first: their tells in flight still reach the writer
            worker.stop()
        shutil.rmtree(channel, ignore_errors=True)
        reserved.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0 if pool[0].returncode in (0, None) else 1


def _start(pool: list[_Worker], stop: threading.Event) -> bool:
    """Starts the workers one after the other; False when one exited before it was ready."""
    for worker in pool:  # the writer first: the readers replay what it loads
        worker.start()
        if not worker.wait_ready(stop):
            if not stop.is_set():
                print(f"tracekb: {worker.name} exited before it was ready ({_exit(worker.returncode or 0)})",
                      file=sys.stderr, flush=True)
            return False
    return True


def _reserve(host: str, port: int) -> socket.socket:
    """The port, bound (SO_REUSEPORT) but not listening: only the workers' sockets get connections."""
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    return sock


class _Worker:
    """One worker process: started, watched, started again, stopped."""

    def __init__(self, index: int, channel: Path, options: dict[str, Any]) -> None:
        self.index = index
        self.config = json.dumps({"index": index, "channel": str(channel), "options": options})
        self.metrics = channel / "metrics"
        self.role = "writer" if index == 0 else "reader"
        self.process: subprocess.Popen[bytes] | None = None
        self.ready = threading.Event()
        self.failures = 0  # exits before ready, in a row
        self.restart_at: float | None = None

    @property
    def name(self) -> str:
        pid = f", pid {self.process.pid}" if self.process is not None else ""
        return f"worker {self.index} ({self.role}{pid})"

    @property
    def returncode(self) -> int | None:
        return None if self.process is None else self.process.returncode

    def start(self) -> None:
        self.ready.clear()
        self.restart_at = None
        # A process group of its own: a terminal's Ctrl-C reaches the parent alone, which stops
        # the readers before the writer.
        self.process = subprocess.Popen([sys.executable, "-c", _CHILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        env={**os.environ, "PROMETHEUS_MULTIPROC_DIR": str(self.metrics)},
                                        process_group=0)
        assert self.process.stdin is not None
        self.process.stdin.write(self.config.encode())
        self.process.stdin.close()
        threading.Thread(target=self._watch, args=(self.process,), name=f"tracekb-worker-{self.index}",
                         daemon=True).start()

    def _watch(self, process: subprocess.Popen[bytes]) -> None:
        """Reads the worker's stdout: `ready` once it listens."""
        assert process.stdout is not None
        for line in process.stdout:
            if line.strip() == b"ready":
                self.failures = 0
                print(f"tracekb: {self.name} ready", file=sys.stderr, flush=True)
                self.ready.set()

    def wait_ready(self, stop: threading.Event) -> bool:
        """Whether the worker became ready before it exited or `stop` was set."""
        assert self.process is not None
        while not stop.is_set():
            if self.ready.wait(0.1):
                return True
            if self.process.poll() is not None:
                return self.ready.is_set()
        return False

    def tend(self) -> None:
        """Starts the worker again when it has exited, after its delay."""
        if self.process is None or self.process.poll() is None:
            return
        now = time.monotonic()
        if self.restart_at is None:
            # Its counts stay in the sums; its gauges of live processes go.
            multiprocess.mark_process_dead(self.process.pid, str(self.metrics))
            if not self.ready.is_set():
                self.failures += 1
            delay = min(5.0, 0.5 * 2 ** max(0, self.failures - 1))
            self.restart_at = now + delay
            print(f"tracekb: {self.name} exited ({_exit(self.process.returncode)}); starting it again in "
                  f"{delay:.1f} s", file=sys.stderr, flush=True)
        elif now >= self.restart_at:
            self.start()

    def stop(self) -> None:
        if self.process is None or self.process.poll() is not None:
            return
        self.process.terminate()
        try:
            self.process.wait(STOP_WITHIN)
        except subprocess.TimeoutExpired:
            print(f"tracekb: {self.name} did not stop in {STOP_WITHIN:.0f} s; killed", file=sys.stderr, flush=True)
            self.process.kill()
            self.process.wait()


def _exit(code: int) -> str:
    if code < 0:
        try:
            return f"signal {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit code {code}"


def child_main() -> None:
    """A worker: its configuration on stdin, then `service.server.serve` until SIGTERM."""
    from tracekb.kb.errors import QueryError

    from .server import Worker, serve

    _die_with_parent()
    config = json.loads(sys.stdin.read())
    worker = Worker(config["index"], Path(config["channel"]))
    try:
        code = serve(**config["options"], worker=worker)
    except (QueryError, OSError, ValueError) as exc:  # ValueError: e.g. a tokens.json that is not JSON
        print(f"tracekb: worker {worker.index}: {exc}", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # as `tracekb` does: libswipl's exit hook would warn about the engine thread


def _die_with_parent() -> None:
    """SIGTERM to this worker when the parent dies (Linux), so that no worker outlives it."""
    parent = os.getppid()
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)
