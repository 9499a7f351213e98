"""The bridge to SWI-Prolog: one crossing per request, one request at a time.

Everything else in the package talks to Prolog through `PrologBridge.request`,
so swapping in janus-swi later touches this module only; the request texts it
carries are built by `tracekb.kb.engine.protocol`.

pyswip is used to find and initialise libswipl.  Requests do not go through
pyswip's query objects (which fail with NestedQueryError when several threads
use them); they call the single entry point `kb_api:tracekb_request/3`
through `_swipl`, a small C extension (kb/engine/_swipl.c), in one foreign call
that also turns the reply term into Python values (no JSON text in between).
Through ctypes the same request took ten foreign calls, about 6 µs.  A
process-wide lock lets one request run at a time.  The calling thread runs it
on its own Prolog engine, attached the first time the thread calls, so
SWI-Prolog knows that thread's C stack and guards it.  Handing each request to
one dedicated thread through a queue would cost about 70 µs of thread wake-up
per request on this 2-core machine; the lock costs about 1 µs.
"""

from __future__ import annotations

import atexit
import threading
from pathlib import Path
from typing import Any

from . import _swipl, protocol

PROLOG_DIR = Path(__file__).parents[1] / "prolog"
ENTRY_MODULE = PROLOG_DIR / "kb_api.pl"

_init_lock = threading.Lock()

#: What `PrologBridge.request(..., wait=False)` returns when another thread's request is running.
BUSY: Any = object()
_runtime: "_Runtime | None" = None


class _Runtime:
    """libswipl loaded and initialised once per process."""

    def __init__(self) -> None:
        from pyswip import Prolog

        prolog = Prolog()
        # Libraries declare their own helpers with autoload/2, loaded at their first call: in
        # an ask, under its time limit, whose signal can stop the load half-way and leave the
        # helper undefined for the life of the process (seen under load: the plan questions
        # failed with solution_sequences:empty_nb_set/1 unknown).  With the flag off while the
        # Prolog side loads, autoload/2 loads at once, as use_module/2 does.
        list(prolog.query("set_prolog_flag(autoload, false)"))
        prolog.consult(str(ENTRY_MODULE).replace("\\", "/"))
        list(prolog.query("set_prolog_flag(autoload, true)"))
        self.local = threading.local()
        self.lock = threading.RLock()
        self.stack_limit = 1 << 30
        # Runs before pyswip's own exit hook (atexit is last-in, first-out),
        # so Prolog halts with no thread of ours still running.
        atexit.register(self._shutdown)

    def call(self, request: str, payload: str, max_bytes: int = 0, wait: bool = True, as_json: bool = False) -> Any:
        """Calls `kb_api:tracekb_request/3`; returns its reply as Python values, an ask's
        answer as JSON bytes with `as_json`.  With `wait` false it returns `BUSY` at once
        instead of waiting for another thread's request."""
        if not self.lock.acquire(wait):
            return BUSY
        try:
            if not getattr(self.local, "ready", False):
                self._prepare_thread()
            reply = _swipl.request(request, payload, max_bytes, as_json)
        finally:
            self.lock.release()
        if reply is None:
            raise RuntimeError(f"Prolog request failed: {request}")
        return reply

    def _prepare_thread(self) -> None:
        """Gives the calling thread a Prolog engine with the engine flags set."""
        if _swipl.attach_engine():
            self.local.engine = _ThreadEngine()
        self.local.ready = True
        self.call(protocol.configure(self.stack_limit), "")

    def _shutdown(self) -> None:
        self.call(protocol.shutdown(), "")


class _ThreadEngine:
    """Releases a thread's Prolog engine when the thread's locals are freed."""

    def __del__(self) -> None:
        _swipl.destroy_engine()


def _get_runtime() -> _Runtime:
    global _runtime
    with _init_lock:
        if _runtime is None:
            _runtime = _Runtime()
        return _runtime


class PrologBridge:
    """Sends requests to `kb_api:tracekb_request/3` and returns their replies."""

    def __init__(self) -> None:
        self._rt = _get_runtime()

    def exclusive(self) -> threading.RLock:
        """The bridge's lock: held, it keeps other threads' requests out while
        this thread goes on making its own (`with bridge.exclusive(): ...`)."""
        return self._rt.lock

    def request(self, request: str, payload: str = "", max_bytes: int = 0, wait: bool = True,
                as_json: bool = False) -> Any:
        """Runs one request; returns its reply as JSON-able Python values.

        An ask's answer (each answer of an `ask_each`) over `max_bytes`, counted as
        8 bytes a value plus the UTF-8 bytes of its texts, is a `resource_error`
        reply instead; 0 is no limit.  Other replies have no size limit.  With `wait`
        false, a request that would wait for another thread's returns `BUSY` instead.

        With `as_json`, an ask's answer is its JSON text as `bytes`, byte for byte what
        `orjson.dumps` writes of the Python values, made in C without taking the GIL per
        answer; an answer that text cannot be made for (kb/engine/_swipl.c says which) is
        still Python values."""
        return self._rt.call(request, payload, max_bytes, wait, as_json)
