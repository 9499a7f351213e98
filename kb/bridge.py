"""The bridge to SWI-Prolog: one crossing per request, one request at a time.

Everything else in the package talks to Prolog through `PrologBridge.request`,
so swapping pyswip for janus-swi later touches this module only.

pyswip is used to find and initialise libswipl.  Requests do not go through
pyswip's query objects (which fail with NestedQueryError when several threads
use them); they call the single entry point `kb_api:tracekb_request/3`
through the C interface.  A process-wide lock lets one request run at a
time.  The calling thread runs it on its own Prolog engine, attached the
first time the thread calls (`PL_thread_attach_engine`), so SWI-Prolog
knows that thread's C stack and guards it.  Handing each request to one
dedicated thread through a queue would cost about 70 µs of thread wake-up
per request on this 2-core machine; the lock costs about 1 µs.
"""

from __future__ import annotations

import atexit
import ctypes
import json
import threading
from pathlib import Path
from typing import Any

PROLOG_DIR = Path(__file__).parent / "prolog"
ENTRY_MODULE = PROLOG_DIR / "kb_api.pl"

_init_lock = threading.Lock()
_runtime: "_Runtime | None" = None


class _Runtime:
    """libswipl loaded and initialised once per process."""

    def __init__(self) -> None:
        from pyswip import Prolog
        import pyswip.core as core

        self.core = core
        lib = core._lib
        self.lib = lib
        prolog = Prolog()
        prolog.consult(str(ENTRY_MODULE).replace("\\", "/"))

        lib.PL_put_chars.restype = ctypes.c_int
        lib.PL_put_chars.argtypes = [ctypes.c_size_t, ctypes.c_int, ctypes.c_size_t, ctypes.c_char_p]
        lib.PL_get_nchars.restype = ctypes.c_int
        lib.PL_get_nchars.argtypes = [
            ctypes.c_size_t,
            ctypes.POINTER(ctypes.c_size_t),
            ctypes.POINTER(ctypes.c_char_p),
            ctypes.c_uint,
        ]
        lib.PL_new_term_refs.restype = ctypes.c_size_t
        lib.PL_new_term_refs.argtypes = [ctypes.c_int]
        lib.PL_open_foreign_frame.restype = ctypes.c_size_t
        lib.PL_discard_foreign_frame.argtypes = [ctypes.c_size_t]
        lib.PL_predicate.restype = ctypes.c_void_p
        lib.PL_predicate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p]
        lib.PL_call_predicate.restype = ctypes.c_int
        lib.PL_call_predicate.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t]
        lib.PL_mark_string_buffers.argtypes = [ctypes.POINTER(ctypes.c_void_p)]
        lib.PL_release_string_buffers_from_mark.argtypes = [ctypes.c_void_p]

        lib.PL_thread_self.restype = ctypes.c_int
        lib.PL_thread_attach_engine.restype = ctypes.c_int
        lib.PL_thread_attach_engine.argtypes = [ctypes.c_void_p]
        lib.PL_thread_destroy_engine.restype = ctypes.c_int
        self.local = threading.local()
        self.predicate = lib.PL_predicate(b"tracekb_request", 3, b"kb_api")
        self.put_flags = core.PL_STRING | core.REP_UTF8
        self.get_flags = core.CVT_STRING | core.REP_UTF8 | core.BUF_STACK
        self.call_flags = core.PL_Q_NODEBUG | core.PL_Q_CATCH_EXCEPTION
        self.lock = threading.RLock()
        self.stack_limit = 1 << 30
        # Runs before pyswip's own exit hook (atexit is last-in, first-out),
        # so Prolog halts with no thread of ours still running.
        atexit.register(self._shutdown)

    def call(self, request: str, payload: str) -> str:
        """Calls `kb_api:tracekb_request/3`; returns the reply's JSON text."""
        lib = self.lib
        req = request.encode("utf-8")
        data = payload.encode("utf-8")
        with self.lock:
            if not getattr(self.local, "ready", False):
                self._prepare_thread()
            # BUF_STACK strings live until released: without the mark every
            # reply would stay allocated for the life of the process.
            mark = ctypes.c_void_p()
            lib.PL_mark_string_buffers(ctypes.byref(mark))
            fid = lib.PL_open_foreign_frame()
            t = lib.PL_new_term_refs(3)
            lib.PL_put_chars(t, self.put_flags, len(req), req)
            lib.PL_put_chars(t + 1, self.put_flags, len(data), data)
            reply = None
            if lib.PL_call_predicate(None, self.call_flags, self.predicate, t):
                size, out = self.local.size, self.local.out
                if lib.PL_get_nchars(t + 2, size.ref, out.ref, self.get_flags):
                    reply = ctypes.string_at(out.value, size.value.value).decode("utf-8")
            lib.PL_discard_foreign_frame(fid)
            lib.PL_release_string_buffers_from_mark(mark)
        if reply is None:
            raise RuntimeError(f"Prolog request failed: {request}")
        return reply

    def _prepare_thread(self) -> None:
        """Gives the calling thread a Prolog engine with the engine flags set."""
        if self.lib.PL_thread_self() == -1:
            if self.lib.PL_thread_attach_engine(None) < 0:
                raise RuntimeError("SWI-Prolog could not attach an engine to this thread")
            self.local.engine = _ThreadEngine(self.lib)
        # The reply's size and address, reused by every call of this thread.
        self.local.size = _Out(ctypes.c_size_t())
        self.local.out = _Out(ctypes.c_char_p())
        self.local.ready = True
        self.call(f"configure({int(self.stack_limit)})", "")

    def _shutdown(self) -> None:
        self.call("shutdown", "")


class _Out:
    """A C output argument and a reference to pass it by."""

    def __init__(self, value: ctypes.c_size_t | ctypes.c_char_p) -> None:
        self.value = value
        self.ref = ctypes.byref(value)


class _ThreadEngine:
    """Releases a thread's Prolog engine when the thread's locals are freed."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        self._lib = lib

    def __del__(self) -> None:
        self._lib.PL_thread_destroy_engine()


def _get_runtime() -> _Runtime:
    global _runtime
    with _init_lock:
        if _runtime is None:
            _runtime = _Runtime()
        return _runtime


class PrologBridge:
    """Sends requests to `kb_api:tracekb_request/3` and decodes the JSON reply."""

    def __init__(self) -> None:
        self._rt = _get_runtime()

    def exclusive(self) -> threading.RLock:
        """The bridge's lock: held, it keeps other threads' requests out while
        this thread goes on making its own (`with bridge.exclusive(): ...`)."""
        return self._rt.lock

    def request_text(self, request: str, payload: str = "") -> str:
        """Runs one request; returns the raw JSON text of the reply."""
        return self._rt.call(request, payload)

    def request(self, request: str, payload: str = "") -> dict[str, Any]:
        """Runs one request and returns the decoded reply."""
        return json.loads(self.request_text(request, payload))
