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

    With request's as_json, an answer is written as JSON text instead, by
    json_value() below, without taking the GIL back: the ask thread's batch
    of asks then takes the GIL once, not once an answer, while the event
    loop serves HTTP, and the service writes the bytes as they are.  The
    text is byte for byte what orjson.dumps writes of the Python values
    (service/app.py wrote those before); an answer it cannot write so (an
    integer beyond 64 bits, a float that is no finite number, a nesting
    deeper than JSON_DEPTH, a text that is no valid UTF-8, an answer over
    the size limit or of a wrong shape) is converted to Python values as
    without as_json, which also gives the same errors.

    The caller holds the bridge's lock, so one request runs at a time, on
    the calling thread's own Prolog engine (attach_engine/0); the state
    below belongs to that one request.
*/

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <SWI-Prolog.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* Answers nesting deeper than this are left to the Python conversion
   (orjson refuses more than 255 levels; the service then uses json.dumps). */
#define JSON_DEPTH 200

/* A converted answer: Python values, or JSON text (as_json). */
typedef struct
{   PyObject *value;
    char *json;
    size_t json_len;
} answer_t;

/* The request being run: its thread state while the GIL is released,
   its converted answers, their size limit, and whether they are JSON. */
static PyThreadState *released = NULL;
static answer_t *answers = NULL;
static size_t answer_count = 0, answer_space = 0;
static int answers_open = 0;
static Py_ssize_t answer_limit;
static int as_json = 0;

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

    if ( PL_get_arg(1, t, arg) && PL_get_int64(arg, &i) && answers_open &&
         i >= 0 && (size_t)i < answer_count )
    {   answer_t *a = &answers[i];
        if ( a->value != NULL )
        {   answer = a->value;
            Py_INCREF(answer);
        } else
            answer = PyBytes_FromStringAndSize(a->json, (Py_ssize_t)a->json_len);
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

/* JSON text of an answer (as_json), written as orjson.dumps writes the
   Python values to_python() makes of it, without the GIL.  Each function
   mirrors its *_to_python() twin above, budget, depth and signals alike.
   They return 1 when written, 0 when the answer is left to to_python()
   (which then refuses it or writes it), and -1 when a Prolog exception
   is pending (the time limit). */

typedef struct
{   char *data;
    size_t len, space;
} jbuf;

static int
jb_room(jbuf *b, size_t more)
{   if ( b->len + more > b->space )
    {   size_t space = b->space ? b->space : 256;
        char *data;
        while ( space < b->len + more )
            space *= 2;
        if ( (data = realloc(b->data, space)) == NULL )
            return 0;
        b->data = data;
        b->space = space;
    }
    return 1;
}

static int
jb_put(jbuf *b, const char *s, size_t len)
{   if ( !jb_room(b, len) )
        return 0;
    memcpy(b->data + b->len, s, len);
    b->len += len;
    return 1;
}

#define jb_char(b, c) ( jb_room(b, 1) ? ((b)->data[(b)->len++] = (c), 1) : 0 )

/* A JSON string of UTF-8 text: `"`, `\` and control characters escaped
   as orjson escapes them; 0 for a surrogate (U+D800..U+DFFF), which
   PyUnicode_DecodeUTF8 refuses. */

static int
json_string(const char *s, size_t len, jbuf *b)
{   static const char hex[] = "0123456789abcdef";
    size_t i, from = 0;

    if ( !jb_room(b, len + 2) )
        return 0;
    b->data[b->len++] = '"';
    for ( i = 0; i < len; i++ )
    {   unsigned char c = (unsigned char)s[i];
        char esc[6];
        size_t n = 2;
        if ( c == 0xED && i + 1 < len && (unsigned char)s[i+1] >= 0xA0 )
            return 0;
        if ( c >= 0x20 && c != '"' && c != '\\' )
            continue;
        esc[0] = '\\';
        switch ( c )
        {   case '"':  esc[1] = '"'; break;
            case '\\': esc[1] = '\\'; break;
            case '\n': esc[1] = 'n'; break;
            case '\r': esc[1] = 'r'; break;
            case '\t': esc[1] = 't'; break;
            case '\b': esc[1] = 'b'; break;
            case '\f': esc[1] = 'f'; break;
            default:
                esc[1] = 'u'; esc[2] = '0'; esc[3] = '0';
                esc[4] = hex[c >> 4]; esc[5] = hex[c & 0xF];
                n = 6;
        }
        if ( !jb_put(b, s + from, i - from) || !jb_put(b, esc, n) )
            return 0;
        from = i + 1;
    }
    return jb_put(b, s + from, len - from) && jb_char(b, '"');
}

/* Text as text_to_python() takes it, counted in the budget. */

static int
json_text(term_t t, jbuf *b)
{   char *text;
    size_t len;
    int got, written = 0;

    PL_STRINGS_MARK();
    got = PL_get_nchars(t, &len, &text, CVT_ATOM|CVT_STRING|CVT_INTEGER|REP_UTF8|BUF_STACK);
    if ( got && (budget -= (Py_ssize_t)len) >= 0 )
        written = json_string(text, len, b);
    PL_STRINGS_RELEASE();
    return written;
}

/* A finite float as orjson writes it: the shortest digits that read back
   as the same double, in positional notation from 1e-5 up to 1e16 (with
   ".0" when it is whole), else as d.ddde+XX / d.ddde-X. */

static int
json_float(double f, jbuf *b)
{   char text[40], digits[20], out[40];
    int precision, exponent, n = 0, k = 0, i;
    const char *p;

    if ( !isfinite(f) )
        return 0;
    if ( f == 0.0 )
        return signbit(f) ? jb_put(b, "-0.0", 4) : jb_put(b, "0.0", 3);
    for ( precision = 1; precision <= 17; precision++ )
    {   snprintf(text, sizeof text, "%.*e", precision - 1, f);
        if ( strtod(text, NULL) == f )
            break;
    }
    p = text;
    if ( *p == '-' )
        out[k++] = *p++;
    for ( ; *p != 'e'; p++ )
    {   if ( *p >= '0' && *p <= '9' )
            digits[n++] = *p;
        else if ( *p != '.' )
            return 0;                   /* a locale's decimal comma */
    }
    exponent = atoi(p + 1);
    while ( n > 1 && digits[n-1] == '0' )
        n--;
    if ( exponent >= -5 && exponent < 16 )
    {   if ( exponent < 0 )
        {   out[k++] = '0';
            out[k++] = '.';
            for ( i = -1; i > exponent; i-- )
                out[k++] = '0';
            for ( i = 0; i < n; i++ )
                out[k++] = digits[i];
        } else
        {   for ( i = 0; i <= exponent; i++ )
                out[k++] = i < n ? digits[i] : '0';
            out[k++] = '.';
            if ( n > exponent + 1 )
                for ( i = exponent + 1; i < n; i++ )
                    out[k++] = digits[i];
            else
                out[k++] = '0';
        }
        return jb_put(b, out, (size_t)k);
    }
    out[k++] = digits[0];
    if ( n > 1 )
    {   out[k++] = '.';
        for ( i = 1; i < n; i++ )
            out[k++] = digits[i];
    }
    k += snprintf(out + k, sizeof out - (size_t)k, "e%c%d", exponent < 0 ? '-' : '+', abs(exponent));
    return jb_put(b, out, (size_t)k);
}

typedef int (*json_writer)(term_t t, int depth, jbuf *b);

static int json_value(term_t t, int depth, jbuf *b);

static int
json_list(term_t t, json_writer write, int depth, jbuf *b)
{   size_t len;
    term_t tail, head;
    int written = 1, first = 1;

    if ( PL_skip_list(t, 0, &len) != PL_LIST )
        return 0;
    tail = PL_copy_term_ref(t);
    head = PL_new_term_ref();
    if ( !jb_char(b, '[') )
        written = 0;
    while ( written > 0 && PL_get_list(tail, head, tail) )
    {   if ( !first && !jb_char(b, ',') )
            written = 0;
        else
            written = write(head, depth, b);
        first = 0;
    }
    PL_reset_term_refs(tail);
    return written > 0 ? jb_char(b, ']') : written;
}

/* A dict, its keys in the order of their texts (dict_to_python() sorts
   them with PyUnicode_Compare: the order of code points, which is that
   of their UTF-8 bytes). */

typedef struct
{   char *text;
    size_t len;
    size_t value_at;
} json_key;

static int
key_before(const json_key *a, const json_key *b)
{   size_t n = a->len < b->len ? a->len : b->len;
    int c = memcmp(a->text, b->text, n);
    return c < 0 || (c == 0 && a->len < b->len);
}

static int
json_dict(term_t t, int depth, jbuf *b)
{   atom_t name;
    size_t arity, n = 0, i;
    term_t arg = PL_new_term_ref();
    json_key keys[MAX_KEYS];
    int written = 0;

    if ( !PL_get_name_arity(t, &name, &arity) || (arity - 1) / 2 > MAX_KEYS )
        goto out;
    for ( ; n < (arity - 1) / 2; n++ )
    {   size_t k = n;
        json_key key;
        char *text;
        int got;
        if ( !PL_get_arg(2*n + 3, t, arg) )
            goto out;
        PL_STRINGS_MARK();
        got = PL_get_nchars(arg, &key.len, &text, CVT_ATOM|CVT_STRING|CVT_INTEGER|REP_UTF8|BUF_STACK);
        if ( got && (budget -= (Py_ssize_t)key.len) >= 0 && (key.text = malloc(key.len + 1)) != NULL )
            memcpy(key.text, text, key.len);
        else
            got = 0;
        PL_STRINGS_RELEASE();
        if ( !got )
            goto out;
        key.value_at = 2*n + 2;
        for ( ; k > 0 && key_before(&key, &keys[k-1]); k-- )
            keys[k] = keys[k-1];
        keys[k] = key;
    }
    written = jb_char(b, '{');
    for ( i = 0; i < n && written > 0; i++ )
    {   if ( (i > 0 && !jb_char(b, ',')) ||
             !json_string(keys[i].text, keys[i].len, b) || !jb_char(b, ':') ||
             !PL_get_arg(keys[i].value_at, t, arg) )
            written = 0;
        else
            written = json_value(arg, depth, b);
    }
    if ( written > 0 )
        written = jb_char(b, '}');
out:
    for ( i = 0; i < n; i++ )
        free(keys[i].text);
    PL_reset_term_refs(arg);
    return written;
}

static int
json_binding_value(term_t value, int depth, jbuf *b)
{   fid_t frame;
    term_t args;
    int written;

    if ( PL_is_atom(value) )
        return jb_put(b, "{\"@id\":", 7) && json_text(value, b) && jb_char(b, '}');
    frame = PL_open_foreign_frame();
    args = PL_new_term_refs(2);
    if ( PL_put_term(args, value) &&
         PL_call_predicate(NULL, PL_Q_NODEBUG|PL_Q_PASS_EXCEPTION, value_json_predicate, args) )
        written = json_value(args+1, depth, b);
    else if ( PL_exception(0) )
    {   PL_close_foreign_frame(frame);  /* keeps the pending exception's term */
        return -1;
    }
    else
        written = 0;
    PL_discard_foreign_frame(frame);
    return written;
}

static int
json_bindings(term_t pairs, int depth, jbuf *b)
{   term_t tail = PL_copy_term_ref(pairs);
    term_t pair = PL_new_term_ref();
    term_t name = PL_new_term_ref();
    term_t value = PL_new_term_ref();
    int written = jb_char(b, '{'), first = 1;

    while ( written > 0 && PL_get_list(tail, pair, tail) )
    {   if ( !PL_is_functor(pair, FUNCTOR_equals2) ||
             !PL_get_arg(1, pair, name) || !PL_get_arg(2, pair, value) )
        {   written = 0;
            break;
        }
        if ( PL_is_variable(value) )
            continue;
        if ( (!first && !jb_char(b, ',')) || !json_text(name, b) || !jb_char(b, ':') )
            written = 0;
        else
            written = json_binding_value(value, depth, b);
        first = 0;
    }
    if ( written > 0 && !PL_get_nil(tail) )
        written = 0;
    PL_reset_term_refs(tail);
    return written > 0 ? jb_char(b, '}') : written;
}

static int
json_compound(term_t t, int depth, jbuf *b)
{   term_t arg;
    int written = 0, rows = PL_is_functor(t, FUNCTOR_rows1);

    if ( !rows && !PL_is_functor(t, FUNCTOR_bindings1) )
        return 0;
    arg = PL_new_term_ref();
    if ( PL_get_arg(1, t, arg) )
        written = rows ? json_list(arg, json_bindings, depth + 1, b)
                       : json_bindings(arg, depth, b);
    PL_reset_term_refs(arg);
    return written;
}

static int
json_value(term_t t, int depth, jbuf *b)
{   double f;
    int64_t i;
    atom_t a;
    char text[24];

    if ( ++depth > JSON_DEPTH || (budget -= 8) < 0 )
        return 0;
    if ( --signal_countdown <= 0 )
    {   signal_countdown = SIGNAL_EVERY;
        if ( PL_handle_signals() < 0 )
            return -1;
    }
    switch ( PL_term_type(t) )
    {   case PL_ATOM:
            if ( PL_get_atom(t, &a) )
            {   if ( a == ATOM_true )
                    return jb_put(b, "true", 4);
                if ( a == ATOM_false )
                    return jb_put(b, "false", 5);
                if ( a == ATOM_null )
                    return jb_put(b, "null", 4);
            }
            return json_text(t, b);
        case PL_STRING:
            return json_text(t, b);
        case PL_INTEGER:
            if ( !PL_get_int64(t, &i) )
                return 0;
            return jb_put(b, text, (size_t)snprintf(text, sizeof text, "%lld", (long long)i));
        case PL_FLOAT:
            return PL_get_float(t, &f) && json_float(f, b);
        case PL_NIL:
            return jb_put(b, "[]", 2);
        case PL_LIST_PAIR:
            return json_list(t, json_value, depth, b);
        case PL_DICT:
            return json_dict(t, depth, b);
        case PL_TERM:
            return json_compound(t, depth, b);
        default:
            return 0;
    }
}

/* Room for one more answer in answers (no GIL needed). */

static int
answer_room(void)
{   if ( answer_count == answer_space )
    {   size_t space = answer_space ? 2*answer_space : 16;
        answer_t *more = realloc(answers, space*sizeof(answer_t));
        if ( more == NULL )
            return 0;
        answers = more;
        answer_space = space;
    }
    return 1;
}

static void
free_answers(void)
{   size_t i;

    for ( i = 0; i < answer_count; i++ )
    {   Py_XDECREF(answers[i].value);
        free(answers[i].json);
    }
    answer_count = 0;
    answers_open = 0;
}

/* kb_api:python_answer(+Answer, -Index): Answer converted, inside the
   calling ask's time limit, as the Index-th answer of the request: as
   JSON text without the GIL when the request is as_json and it can be,
   else as Python values. */

static foreign_t
python_answer(term_t answer, term_t index)
{
    PyObject *value;
    int interrupted = 0, written;
    size_t at = 0;
    int stored = 0;
    foreign_t result;

    if ( released == NULL || !answers_open )
        return PL_permission_error("convert", "answer outside a bridge request", answer);
    if ( !answer_room() )
        return PL_resource_error("memory");
    if ( as_json )
    {   jbuf b = {NULL, 0, 0};
        budget = budget_limit = answer_limit > 0 ? answer_limit : PY_SSIZE_T_MAX;
        in_prolog = 1;
        signal_countdown = SIGNAL_EVERY;
        written = json_value(answer, 0, &b);
        in_prolog = 0;
        if ( written > 0 )
        {   at = answer_count++;
            answers[at].value = NULL;
            answers[at].json = b.data;
            answers[at].json_len = b.len;
            return PL_unify_int64(index, (int64_t)at);
        }
        free(b.data);
        if ( written < 0 )
            return FALSE;               /* with Prolog's exception pending */
    }
    PyEval_RestoreThread(released);
    in_prolog = 1;
    signal_countdown = SIGNAL_EVERY;
    value = limited_to_python(answer, answer_limit);
    in_prolog = 0;
    if ( value != NULL )
    {   at = answer_count++;
        answers[at].value = value;
        answers[at].json = NULL;
        stored = 1;
    } else if ( (interrupted = PyErr_ExceptionMatches(Interrupted)) )
        PyErr_Clear();
    if ( stored )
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
"request(request, payload, max_bytes=0, as_json=False) -> reply | None\n\n"
"Calls kb_api:tracekb_request(+Request, +Payload, -Reply) on this thread's\n"
"engine; returns Reply as Python values (dict, list, str, int, float, bool,\n"
"None), or None when the call failed.  An ask's answer larger than\n"
"max_bytes (0: no limit), counted as 8 bytes a value plus the UTF-8 bytes\n"
"of its texts, or any reply nesting deeper than 800 levels, is a\n"
"resource_error reply instead.  With as_json, an ask's answer is its JSON\n"
"text (bytes, as orjson.dumps writes the values) where it can be written so.");

static PyObject *
request(PyObject *module, PyObject *args)
{
    const char *request_text, *payload;
    Py_ssize_t request_len, payload_len, max_bytes = 0;
    int json = 0;
    fid_t frame;
    term_t t;
    int called;
    PyObject *reply = NULL;

    if ( !PyArg_ParseTuple(args, "s#s#|np:request",
                           &request_text, &request_len, &payload, &payload_len, &max_bytes, &json) )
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
    answers_open = 1;
    answer_limit = max_bytes;
    as_json = json;
    released = PyEval_SaveThread();
    called = PL_call_predicate(NULL, PL_Q_NODEBUG|PL_Q_CATCH_EXCEPTION,
                               request_predicate, t);
    PyEval_RestoreThread(released);
    released = NULL;
    if ( called )
        reply = limited_to_python(t+2, 0);
    free_answers();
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
