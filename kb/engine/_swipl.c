/*  TraceKB: the C side of the bridge to SWI-Prolog (kb/bridge.py).

    A request through ctypes took ten foreign calls of about 0.6 µs each,
    a sixth of a whole ground ask.  Here it is one call: the request and
    payload go in as Prolog strings, kb_api:tracekb_request/3 runs with
    the GIL released, and its reply term comes back as Python values.

    The reply used to be JSON text written by Prolog and read by
    json.loads: for a 10-solution answer that was 6 µs of writing and 5 µs
    of reading, a quarter of the ask.  Converting the term here takes
    about 2 µs.  Reply terms are JSON-shaped (see kb_api.pl): dicts,
    lists, strings, numbers, the atoms true, false and null, other atoms
    as strings, and two forms for query solutions, rows(Rows) and
    bindings(Pairs), whose IRI values become {"@id": IRI} here and whose
    other values are encoded by kb_terms:value_json/2.

    An ask's answer is converted inside its time limit, by the foreign
    predicate kb_api:python_answer/2, which this module defines: it takes
    the GIL back, converts the answer, and handles Prolog's signals as it
    goes, so the time limit stops a huge one.  The answer waits in a list
    until the request returns, its reply term naming it converted(Index).
    An answer is also limited in size (request's max_bytes).

    The caller holds the bridge's lock, so one request runs at a time, on
    the calling thread's own Prolog engine (attach_engine/0); the state
    below belongs to that one request.
*/

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <SWI-Prolog.h>

/* Deeper answers are refused: json.dumps, which writes them for HTTP,
   stops at Python's recursion limit (1000 frames, some of them taken). */
#define MAX_DEPTH 800

/* Prolog's signals (the time limit) are handled every this many values. */
#define SIGNAL_EVERY 4096

static predicate_t request_predicate = NULL;
static predicate_t value_json_predicate = NULL;
static atom_t ATOM_true, ATOM_false, ATOM_null;
static functor_t FUNCTOR_rows1, FUNCTOR_bindings1, FUNCTOR_equals2, FUNCTOR_converted1;
static PyObject *id_key = NULL;                 /* "@id" */
static PyObject *LimitError = NULL;             /* an answer over a limit */
static PyObject *Interrupted = NULL;            /* a Prolog exception is pending */

/* The request being run: its thread state while the GIL is released,
   its converted answers, and the size limit of each. */
static PyThreadState *released = NULL;
static PyObject *answers = NULL;
static Py_ssize_t answer_limit;

/* The conversion under way: what is left of its size limit (8 bytes a
   value plus the UTF-8 bytes of its texts, about its JSON size), that
   limit, and whether it runs inside Prolog, handling signals. */
static Py_ssize_t budget, budget_limit;
static int in_prolog = 0;
static int signal_countdown;

static PyObject *to_python(term_t t, int depth);

static PyObject *
over_budget(void)
{
    return PyErr_Format(LimitError, "the answer exceeds %zd bytes, the limit of an answer "
                        "(8 bytes a value plus its texts)", budget_limit);
}

/* A reply term that is not JSON-shaped is a bug of the Prolog side. */

static PyObject *
shape_error(const char *what, term_t t)
{
    char *text;

    PL_STRINGS_MARK();
    if ( PL_get_chars(t, &text, CVT_WRITEQ|BUF_STACK|REP_UTF8) )
        PyErr_Format(PyExc_RuntimeError, "Prolog reply has %s: %s", what, text);
    else
        PyErr_Format(PyExc_RuntimeError, "Prolog reply has %s", what);
    PL_STRINGS_RELEASE();
    return NULL;
}

/* The text of an atom, a string or a dict's integer key.  Its buffer is
   released right away, so a long reply does not pile them up. */

static PyObject *
text_to_python(term_t t)
{
    char *text;
    size_t len;
    PyObject *result = NULL;
    int got;

    PL_STRINGS_MARK();
    got = PL_get_nchars(t, &len, &text, CVT_ATOM|CVT_STRING|CVT_INTEGER|REP_UTF8|BUF_STACK);
    if ( got && (budget -= (Py_ssize_t)len) >= 0 )
        result = PyUnicode_DecodeUTF8(text, (Py_ssize_t)len, NULL);
    PL_STRINGS_RELEASE();
    if ( !got )
        return shape_error("a value that is no text", t);
    if ( budget < 0 )
        return over_budget();
    return result;
}

static PyObject *
integer_to_python(term_t t)
{
    int64_t i;
    char *text;
    PyObject *result = NULL;
    int got;

    if ( PL_get_int64(t, &i) )
        return PyLong_FromLongLong((long long)i);
    PL_STRINGS_MARK();
    got = PL_get_chars(t, &text, CVT_INTEGER|BUF_STACK);
    if ( got )
        result = PyLong_FromString(text, NULL, 10);
    PL_STRINGS_RELEASE();
    if ( !got )
        return shape_error("an unreadable integer", t);
    return result;
}

static PyObject *
atom_to_python(term_t t)
{
    atom_t a;

    if ( PL_get_atom(t, &a) )
    {   if ( a == ATOM_true )
            Py_RETURN_TRUE;
        if ( a == ATOM_false )
            Py_RETURN_FALSE;
        if ( a == ATOM_null )
            Py_RETURN_NONE;
    }
    return text_to_python(t);
}

/* A proper list as a Python list, each element converted by convert. */

typedef PyObject *(*converter)(term_t t, int depth);

static PyObject *
list_of(term_t t, converter convert, int depth)
{
    size_t len;
    Py_ssize_t i = 0;
    term_t tail = PL_copy_term_ref(t);
    term_t head = PL_new_term_ref();
    PyObject *list = NULL;

    if ( PL_skip_list(t, 0, &len) != PL_LIST )
        shape_error("a partial list", t);
    else if ( (list = PyList_New((Py_ssize_t)len)) != NULL )
    {   while ( PL_get_list(tail, head, tail) )
        {   PyObject *item = convert(head, depth);
            if ( item == NULL )
            {   Py_CLEAR(list);
                break;
            }
            PyList_SET_ITEM(list, i++, item);
        }
    }
    PL_reset_term_refs(tail);
    return list;
}

/* A dict's arguments are its tag, then value-key pairs in the order of
   the keys' handles.  The Python dict gets them in their standard order,
   as dict_pairs/3 gives them (replies have few keys: insertion sort). */

#define MAX_KEYS 64

static PyObject *
dict_to_python(term_t t, int depth)
{
    atom_t name;
    size_t arity, n = 0, i;
    term_t arg = PL_new_term_ref();
    PyObject *keys[MAX_KEYS];
    size_t value_at[MAX_KEYS];
    PyObject *dict = NULL;

    if ( !PL_get_name_arity(t, &name, &arity) || (arity - 1) / 2 > MAX_KEYS )
    {   shape_error("a dict of too many keys", t);
        goto out;
    }
    for ( ; n < (arity - 1) / 2; n++ )
    {   size_t k = n;
        PyObject *key;
        if ( !PL_get_arg(2*n + 3, t, arg) || (key = text_to_python(arg)) == NULL )
            goto out;
        for ( ; k > 0 && PyUnicode_Compare(keys[k-1], key) > 0; k-- )
        {   keys[k] = keys[k-1];
            value_at[k] = value_at[k-1];
        }
        keys[k] = key;
        value_at[k] = 2*n + 2;
    }
    if ( (dict = PyDict_New()) == NULL )
        goto out;
    for ( i = 0; i < n; i++ )
    {   PyObject *value = NULL;
        int ok = PL_get_arg(value_at[i], t, arg) &&
                 (value = to_python(arg, depth)) != NULL &&
                 PyDict_SetItem(dict, keys[i], value) == 0;
        Py_XDECREF(value);
        if ( !ok )
        {   Py_CLEAR(dict);
            break;
        }
    }
out:
    for ( i = 0; i < n; i++ )
        Py_DECREF(keys[i]);
    PL_reset_term_refs(arg);
    return dict;
}

/* A solution's value: an IRI atom is {"@id": IRI}; anything else is
   what kb_terms:value_json/2 makes of it. */

static PyObject *
binding_value_to_python(term_t value, int depth)
{
    PyObject *iri, *result = NULL;
    fid_t frame;
    term_t args;

    if ( PL_is_atom(value) )
    {   if ( (iri = text_to_python(value)) == NULL )
            return NULL;
        if ( (result = PyDict_New()) != NULL && PyDict_SetItem(result, id_key, iri) < 0 )
            Py_CLEAR(result);
        Py_DECREF(iri);
        return result;
    }
    frame = PL_open_foreign_frame();
    args = PL_new_term_refs(2);
    if ( PL_put_term(args, value) &&
         PL_call_predicate(NULL, PL_Q_NODEBUG|(in_prolog ? PL_Q_PASS_EXCEPTION : PL_Q_CATCH_EXCEPTION),
                           value_json_predicate, args) )
        result = to_python(args+1, depth);
    else if ( in_prolog && PL_exception(0) )
    {   PyErr_SetNone(Interrupted);
        PL_close_foreign_frame(frame);  /* keeps the pending exception's term */
        return NULL;
    }
    else
        shape_error("a value kb_terms:value_json/2 does not encode", value);
    PL_discard_foreign_frame(frame);
    return result;
}

/* bindings(Pairs): the object of the bound Name=Value pairs. */

static PyObject *
bindings_to_python(term_t pairs, int depth)
{
    term_t tail = PL_copy_term_ref(pairs);
    term_t pair = PL_new_term_ref();
    term_t name = PL_new_term_ref();
    term_t value = PL_new_term_ref();
    PyObject *dict = PyDict_New();

    while ( dict != NULL && PL_get_list(tail, pair, tail) )
    {   PyObject *key = NULL, *item = NULL;
        int ok;
        if ( !PL_is_functor(pair, FUNCTOR_equals2) ||
             !PL_get_arg(1, pair, name) || !PL_get_arg(2, pair, value) )
        {   shape_error("a binding that is no Name=Value", pair);
            Py_CLEAR(dict);
            break;
        }
        if ( PL_is_variable(value) )
            continue;
        ok = (key = text_to_python(name)) != NULL &&
             (item = binding_value_to_python(value, depth)) != NULL &&
             PyDict_SetItem(dict, key, item) == 0;
        Py_XDECREF(key);
        Py_XDECREF(item);
        if ( !ok )
            Py_CLEAR(dict);
    }
    PL_reset_term_refs(tail);
    return dict;
}

static PyObject *
converted_answer(term_t t)
{
    term_t arg = PL_new_term_ref();
    int64_t i;
    PyObject *answer = NULL;

    if ( PL_get_arg(1, t, arg) && PL_get_int64(arg, &i) && answers != NULL &&
         i >= 0 && i < PyList_GET_SIZE(answers) )
    {   answer = PyList_GET_ITEM(answers, (Py_ssize_t)i);
        Py_INCREF(answer);
    } else
        shape_error("no such converted answer", t);
    PL_reset_term_refs(arg);
    return answer;
}

static PyObject *
compound_to_python(term_t t, int depth)
{
    term_t arg;
    PyObject *result;
    int rows = PL_is_functor(t, FUNCTOR_rows1);

    if ( PL_is_functor(t, FUNCTOR_converted1) )
        return converted_answer(t);
    if ( !rows && !PL_is_functor(t, FUNCTOR_bindings1) )
        return shape_error("a term that is no JSON value", t);
    arg = PL_new_term_ref();
    if ( PL_get_arg(1, t, arg) )
        result = rows ? list_of(arg, bindings_to_python, depth + 1)   /* rows(Rows) */
                      : bindings_to_python(arg, depth);
    else
        result = shape_error("a malformed term", t);
    PL_reset_term_refs(arg);
    return result;
}

static PyObject *
to_python(term_t t, int depth)
{
    double f;

    if ( ++depth > MAX_DEPTH )
        return PyErr_Format(LimitError, "the answer nests deeper than %d levels", MAX_DEPTH);
    if ( (budget -= 8) < 0 )
        return over_budget();
    if ( in_prolog && --signal_countdown <= 0 )
    {   signal_countdown = SIGNAL_EVERY;
        if ( PL_handle_signals() < 0 )
        {   PyErr_SetNone(Interrupted);
            return NULL;
        }
    }
    switch ( PL_term_type(t) )
    {   case PL_ATOM:
            return atom_to_python(t);
        case PL_STRING:
            return text_to_python(t);
        case PL_INTEGER:
            return integer_to_python(t);
        case PL_FLOAT:
            if ( !PL_get_float(t, &f) )
                return shape_error("an unreadable float", t);
            return PyFloat_FromDouble(f);
        case PL_NIL:
            return PyList_New(0);
        case PL_LIST_PAIR:
            return list_of(t, to_python, depth);
        case PL_DICT:
            return dict_to_python(t, depth);
        case PL_TERM:
            return compound_to_python(t, depth);
        default:
            return shape_error("a term that is no JSON value", t);
    }
}

/* A value within limit bytes (0: no limit) and MAX_DEPTH, or else the
   error reply of the limit it broke:
   {"error": {"type": "resource_error", "message": ...}}. */

static PyObject *
limited_to_python(term_t t, Py_ssize_t limit)
{
    PyObject *result, *type, *value, *traceback, *message;

    budget = budget_limit = limit > 0 ? limit : PY_SSIZE_T_MAX;
    if ( (result = to_python(t, 0)) != NULL || !PyErr_ExceptionMatches(LimitError) )
        return result;
    PyErr_Fetch(&type, &value, &traceback);
    message = PyObject_Str(value);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(traceback);
    if ( message == NULL )
        return NULL;
    return Py_BuildValue("{s:{s:s,s:N}}", "error", "type", "resource_error", "message", message);
}

/* The Python error of a failed conversion as a Prolog system_error. */

static foreign_t
raise_python_error(void)
{
    PyObject *type, *value, *traceback, *message;
    const char *text = NULL;
    term_t ex = PL_new_term_ref();
    int ok;

    PyErr_Fetch(&type, &value, &traceback);
    message = value != NULL ? PyObject_Str(value) : NULL;
    if ( message != NULL )
        text = PyUnicode_AsUTF8(message);
    PyErr_Clear();
    ok = PL_unify_term(ex, PL_FUNCTOR_CHARS, "error", 2,
                             PL_CHARS, "system_error",
                             PL_FUNCTOR_CHARS, "context", 2,
                               PL_VARIABLE,
                               PL_UTF8_STRING, text != NULL ? text : "answer conversion failed");
    Py_XDECREF(message);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(traceback);
    return ok ? PL_raise_exception(ex) : FALSE;
}

/* kb_api:python_answer(+Answer, -Index): Answer converted, inside the
   calling ask's time limit, as the Index-th answer of the request. */

static foreign_t
python_answer(term_t answer, term_t index)
{
    PyObject *value;
    Py_ssize_t at = -1;
    int interrupted = 0;
    foreign_t result;

    if ( released == NULL )
        return PL_permission_error("convert", "answer outside a bridge request", answer);
    PyEval_RestoreThread(released);
    in_prolog = 1;
    signal_countdown = SIGNAL_EVERY;
    value = limited_to_python(answer, answer_limit);
    in_prolog = 0;
    if ( value != NULL && PyList_Append(answers, value) == 0 )
        at = PyList_GET_SIZE(answers) - 1;
    Py_XDECREF(value);
    if ( at < 0 && (interrupted = PyErr_ExceptionMatches(Interrupted)) )
        PyErr_Clear();
    if ( at >= 0 )
        result = PL_unify_int64(index, (int64_t)at);
    else if ( interrupted )
        result = FALSE;                 /* with Prolog's exception pending */
    else
        result = raise_python_error();
    released = PyEval_SaveThread();
    return result;
}

static int
init_reply_terms(void)
{
    value_json_predicate = PL_predicate("value_json", 2, "kb_terms");
    ATOM_true = PL_new_atom("true");
    ATOM_false = PL_new_atom("false");
    ATOM_null = PL_new_atom("null");
    FUNCTOR_rows1 = PL_new_functor(PL_new_atom("rows"), 1);
    FUNCTOR_bindings1 = PL_new_functor(PL_new_atom("bindings"), 1);
    FUNCTOR_equals2 = PL_new_functor(PL_new_atom("="), 2);
    FUNCTOR_converted1 = PL_new_functor(PL_new_atom("converted"), 1);
    if ( !PL_register_foreign_in_module("kb_api", "python_answer", 2, python_answer, 0) )
        return 0;
    id_key = PyUnicode_InternFromString("@id");
    if ( id_key == NULL )
        return 0;
    request_predicate = PL_predicate("tracekb_request", 3, "kb_api");
    return 1;
}

PyDoc_STRVAR(request_doc,
"request(request, payload, max_bytes=0) -> reply | None\n\n"
"Calls kb_api:tracekb_request(+Request, +Payload, -Reply) on this thread's\n"
"engine; returns Reply as Python values (dict, list, str, int, float, bool,\n"
"None), or None when the call failed.  An ask's answer larger than\n"
"max_bytes (0: no limit), counted as 8 bytes a value plus the UTF-8 bytes\n"
"of its texts, or any reply nesting deeper than 800 levels, is a\n"
"resource_error reply instead.");

static PyObject *
request(PyObject *module, PyObject *args)
{
    const char *request_text, *payload;
    Py_ssize_t request_len, payload_len, max_bytes = 0;
    fid_t frame;
    term_t t;
    int called;
    PyObject *reply = NULL;

    if ( !PyArg_ParseTuple(args, "s#s#|n:request",
                           &request_text, &request_len, &payload, &payload_len, &max_bytes) )
        return NULL;
    if ( PL_thread_self() == -1 )
        return PyErr_Format(PyExc_RuntimeError,
                            "this thread has no Prolog engine (attach_engine first)");
    if ( request_predicate == NULL && !init_reply_terms() )
        return NULL;

    frame = PL_open_foreign_frame();
    t = PL_new_term_refs(3);
    if ( !PL_put_chars(t, PL_STRING|REP_UTF8, (size_t)request_len, request_text) ||
         !PL_put_chars(t+1, PL_STRING|REP_UTF8, (size_t)payload_len, payload) )
    {   PL_discard_foreign_frame(frame);
        return PyErr_NoMemory();
    }
    if ( (answers = PyList_New(0)) == NULL )
    {   PL_discard_foreign_frame(frame);
        return NULL;
    }
    answer_limit = max_bytes;
    released = PyEval_SaveThread();
    called = PL_call_predicate(NULL, PL_Q_NODEBUG|PL_Q_CATCH_EXCEPTION,
                               request_predicate, t);
    PyEval_RestoreThread(released);
    released = NULL;
    if ( called )
        reply = limited_to_python(t+2, 0);
    Py_CLEAR(answers);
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
    LimitError = PyErr_NewException("kb._swipl.LimitError", NULL, NULL);
    Interrupted = PyErr_NewException("kb._swipl.Interrupted", NULL, NULL);
    if ( LimitError == NULL || Interrupted == NULL )
        return NULL;
    return PyModule_Create(&module);
}
