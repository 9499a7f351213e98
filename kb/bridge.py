"""The bridge to SWI-Prolog: one engine, one crossing per request.

Everything else in the package talks to Prolog through `PrologBridge.request`,
so swapping pyswip for janus-swi later touches this module only.

pyswip is used to find and initialise libswipl.  Requests do not go through
pyswip's query objects (which are not safe across threads); they call the
single entry point `kb_api:tracekb_request/3` through the C interface.  One
Prolog engine serves all requests.  A lock serialises access and the calling
thread binds the engine for the duration of its call (`PL_set_engine`), so a
request costs about 8 µs of bridge overhead instead of the ~70 µs of handing
it to a dedicated thread through a queue on this 2-core machine.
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

_PL_ENGINE_SET = 0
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

        lib.PL_create_engine.restype = ctypes.c_void_p
        lib.PL_create_engine.argtypes = [ctypes.c_void_p]
        lib.PL_set_engine.restype = ctypes.c_int
        lib.PL_set_engine.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p)]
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

        self.engine = lib.PL_create_engine(None)
        if not self.engine:
            raise RuntimeError("SWI-Prolog could not create an engine")
        self.predicate = lib.PL_predicate(b"tracekb_request", 3, b"kb_api")
        self.put_flags = core.PL_STRING | core.REP_UTF8
        self.get_flags = core.CVT_STRING | core.REP_UTF8 | core.BUF_STACK
        self.call_flags = core.PL_Q_NODEBUG | core.PL_Q_CATCH_EXCEPTION
        self.lock = threading.RLock()
        # Runs before pyswip's own exit hook (atexit is last-in, first-out),
        # so Prolog halts without a second engine still attached.
        atexit.register(self._destroy_engine)

    def call(self, request: str, payload: str) -> str:
        """Calls `kb_api:tracekb_request/3` on the engine; the reply's JSON text."""
        lib = self.lib
        req = request.encode("utf-8")
        data = payload.encode("utf-8")
        with self.lock:
            old = ctypes.c_void_p()
            if lib.PL_set_engine(self.engine, ctypes.byref(old)) != _PL_ENGINE_SET:
                raise RuntimeError("SWI-Prolog engine is in use")
            try:
                fid = lib.PL_open_foreign_frame()
                t = lib.PL_new_term_refs(3)
                lib.PL_put_chars(t, self.put_flags, len(req), req)
                lib.PL_put_chars(t + 1, self.put_flags, len(data), data)
                ok = lib.PL_call_predicate(None, self.call_flags, self.predicate, t)
                reply = None
                if ok:
                    size = ctypes.c_size_t()
                    out = ctypes.c_char_p()
                    if lib.PL_get_nchars(t + 2, ctypes.byref(size), ctypes.byref(out), self.get_flags):
                        reply = ctypes.string_at(out, size.value).decode("utf-8")
                lib.PL_discard_foreign_frame(fid)
            finally:
                lib.PL_set_engine(None, None)
        if reply is None:
            raise RuntimeError(f"Prolog request failed: {request}")
        return reply

    def _destroy_engine(self) -> None:
        self.call("shutdown", "")
        with self.lock:
            self.lib.PL_destroy_engine.argtypes = [ctypes.c_void_p]
            self.lib.PL_destroy_engine(self.engine)


def _get_runtime() -> _Runtime:
    global _runtime
    with _init_lock:
        if _runtime is None:
            _runtime = _Runtime()
        return _runtime


class PrologBridge:
    """Sends requests to `kb_api:tracekb_request/3` and decodes the JSON reply."""

    def __init__(self, stack_limit: int = 1 << 30) -> None:
        self._rt = _get_runtime()
        self.request(f"configure({int(stack_limit)})")

    def hold(self) -> None:
        """Keeps other threads out until `release`; this thread may go on calling."""
        self._rt.lock.acquire()

    def release(self) -> None:
        self._rt.lock.release()

    def request_text(self, request: str, payload: str = "") -> str:
        """Runs one request; returns the raw JSON text of the reply."""
        return self._rt.call(request, payload)

    def request(self, request: str, payload: str = "") -> dict[str, Any]:
        """Runs one request and returns the decoded reply."""
        return json.loads(self.request_text(request, payload))
