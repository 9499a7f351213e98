/*  TraceKB: the C side of the bridge to SWI-Prolog (kb/bridge.py).

    A request through ctypes took ten foreign calls of about 0.6 µs each,
    a sixth of a whole ground ask.  Here it is one call: the request and
    payload go in as Prolog strings, kb_api:tracekb_request/3 runs with
    the GIL released, and its reply comes back as a Python str.

    The caller holds the bridge's lock, so one request runs at a time, on
    the calling thread's own Prolog engine (attach_engine/0).
*/

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <SWI-Prolog.h>

static predicate_t request_predicate = NULL;

PyDoc_STRVAR(request_doc,
"request(request, payload) -> str | None\n\n"
"Calls kb_api:tracekb_request(+Request, +Payload, -Reply) on this thread's\n"
"engine; returns Reply, or None when the call failed.");

static PyObject *
request(PyObject *module, PyObject *args)
{
    const char *request_text, *payload;
    Py_ssize_t request_len, payload_len;
    fid_t frame;
    term_t t;
    int called;
    char *text;
    size_t len;
    PyObject *reply = NULL;

    if ( !PyArg_ParseTuple(args, "s#s#:request",
                           &request_text, &request_len, &payload, &payload_len) )
        return NULL;
    if ( PL_thread_self() == -1 )
        return PyErr_Format(PyExc_RuntimeError,
                            "this thread has no Prolog engine (attach_engine first)");
    if ( request_predicate == NULL )
        request_predicate = PL_predicate("tracekb_request", 3, "kb_api");

    frame = PL_open_foreign_frame();
    t = PL_new_term_refs(3);
    if ( !PL_put_chars(t, PL_STRING|REP_UTF8, (size_t)request_len, request_text) ||
         !PL_put_chars(t+1, PL_STRING|REP_UTF8, (size_t)payload_len, payload) )
    {   PL_discard_foreign_frame(frame);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    called = PL_call_predicate(NULL, PL_Q_NODEBUG|PL_Q_CATCH_EXCEPTION,
                               request_predicate, t);
    Py_END_ALLOW_THREADS
    /* The reply's UTF-8 in a string buffer released right after it is
       copied.  BUF_MALLOC with PL_free() looked equal, but with it the
       resident memory per stored fact went from 397 to 600 bytes
       (bench.core's memory child, 300k facts), probably because the
       freed replies fragmented the heap the clauses are allocated in. */
    PL_STRINGS_MARK();
    if ( called &&
         PL_get_nchars(t+2, &len, &text, CVT_STRING|REP_UTF8|BUF_STACK) )
        reply = PyUnicode_DecodeUTF8(text, (Py_ssize_t)len, NULL);
    PL_STRINGS_RELEASE();
    PL_discard_foreign_frame(frame);
    if ( reply == NULL && !PyErr_Occurred() )
        Py_RETURN_NONE;
    return reply;
}

PyDoc_STRVAR(attach_engine_doc,
"attach_engine() -> bool\n\n"
"Gives the calling thread a Prolog engine unless it has one; True when it\n"
"made one.");

static PyObject *
attach_engine(PyObject *module, PyObject *unused)
{
    if ( PL_thread_self() != -1 )
        Py_RETURN_FALSE;
    if ( PL_thread_attach_engine(NULL) < 0 )
        return PyErr_Format(PyExc_RuntimeError,
                            "SWI-Prolog could not attach an engine to this thread");
    Py_RETURN_TRUE;
}

PyDoc_STRVAR(destroy_engine_doc,
"destroy_engine() -> None\n\n"
"Releases the calling thread's Prolog engine.");

static PyObject *
destroy_engine(PyObject *module, PyObject *unused)
{
    PL_thread_destroy_engine();
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"request", request, METH_VARARGS, request_doc},
    {"attach_engine", attach_engine, METH_NOARGS, attach_engine_doc},
    {"destroy_engine", destroy_engine, METH_NOARGS, destroy_engine_doc},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "kb._swipl",
    "One call per request into the embedded SWI-Prolog (see kb/bridge.py).",
    -1, methods
};

PyMODINIT_FUNC
PyInit__swipl(void)
{
    return PyModule_Create(&module);
}
