"""The C bridge to SWI-Prolog (kb/engine/_swipl.c): text in and out, threads, engines."""

from __future__ import annotations

import math
import random
import re
import struct
import subprocess
import sys
import threading

import orjson
import pytest

from tracekb.kb import Ask, KnowledgeBase, prolog_text
from tracekb.kb.engine import _swipl


@pytest.fixture()
def kb() -> KnowledgeBase:
    knowledge_base = KnowledgeBase()
    yield knowledge_base
    knowledge_base.close()


def test_text_outside_ascii_crosses_the_bridge_unchanged(kb: KnowledgeBase) -> None:
    text = 'Prüfröhrchen 🤖 "zitiert" \\ Ende'
    kb.tell(f"triple('http://example.org/tube', 'http://example.org/label', {prolog_text.string(text)})")
    answer = kb.ask("triple('http://example.org/tube', 'http://example.org/label', L)")
    assert answer["solutions"] == [{"L": text}]


def test_requests_from_many_threads_each_get_their_own_answer(kb: KnowledgeBase) -> None:
    for i in range(8):
        kb.tell(f"triple('http://example.org/s{i}', 'http://example.org/p', 'http://example.org/o{i}')")
    failures: list[str] = []

    def asker(i: int) -> None:
        for _ in range(50):
            answer = kb.ask(f"triple('http://example.org/s{i}', 'http://example.org/p', O)")
            if answer["solutions"] != [{"O": {"@id": f"http://example.org/o{i}"}}]:
                failures.append(f"thread {i}: {answer}")

    threads = [threading.Thread(target=asker, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert failures == []


def test_a_thread_without_a_prolog_engine_is_refused(kb: KnowledgeBase) -> None:
    errors: list[BaseException] = []

    def bare_call() -> None:
        try:
            _swipl.request("statistics", "")
        except RuntimeError as error:
            errors.append(error)

    thread = threading.Thread(target=bare_call)
    thread.start()
    thread.join()
    assert len(errors) == 1 and "no Prolog engine" in str(errors[0])



# -- answers as JSON text (as_json, issue 21) ---------------------------------------------------
#
# The service used to write each answer with `JSONBytes` (orjson, json.dumps past its limits)
# from the Python values; the bridge now writes that text itself.  Byte for byte the same.

JSON_ASKS = [
    "true", "fail", "triple(nobody, knows, X)",
    'X = "quote \\" backslash \\\\ newline \\n tab \\t bell \\u0007 unit \\u001f del \\u007f slash /"',
    'X = "é ü ß 日本 🤖", Y = \'atom é 🤖\', Z = "\\u0000"',
    "X = 0, Y = -17, Z = 9223372036854775807, W = -9223372036854775808",
    "X = 0.1, Y = -0.0, Z = 1.0e16, W = 1.0e15, V = 1.0e-5, U = 1.0e-6, T = 5.0e-324, S = 1.7976931348623157e308",
    "X = 1.0Inf, Y = -1.0Inf, Z = 1.5NaN",
    "X = [1, [2, [3, [a, \"s\", []]]], 2.5]", "X = " + "[" * 150 + "1" + "]" * 150,
    "X = true, Y = false, Z = null, W = 'http://example.org/x'", "X = f(_, 'Q', \"s\"), Y = _",
    "between(1, 5, X), Y is X * 1.5", "member(X, [a, 1, \"b\", [c]])",
]
# Answers the C writer leaves to the Python values, which still give the text of before.
PYTHON_ASKS = ["X = 123456789012345678901234567890", "X = 9223372036854775808",
               "X = " + "[" * 300 + "1.0e-5" + "]" * 300]


def written_before(answer: dict) -> bytes:
    from tracekb.service.app import JSONBytes

    return JSONBytes(answer).body


def canonical(text: bytes) -> bytes:
    return re.sub(rb"_G?\d+", b"_", text)  # fresh variables are numbered anew by each ask


@pytest.mark.parametrize("explain", [False, True, "all"])
def test_json_answers_are_the_text_the_service_wrote_before(kb: KnowledgeBase, explain: bool | str) -> None:
    kb.tell("triple(tube, label, \"Prüfröhrchen\")")
    for query in [*JSON_ASKS, "triple(tube, label, L)", "triple(tube, nothing, L)"]:
        text = kb.try_ask(Ask(query, explain=explain), as_json=True)
        assert isinstance(text, bytes), query  # written in C, not left to the Python values
        assert canonical(text) == canonical(written_before(kb.ask(query, explain=explain))), query


def test_answers_the_c_writer_leaves_to_python_values_are_written_as_before(kb: KnowledgeBase) -> None:
    for query in PYTHON_ASKS:
        answer = kb.try_ask(Ask(query), as_json=True)
        assert isinstance(answer, dict), query
        assert written_before(answer) == written_before(kb.ask(query))


def test_floats_in_json_answers_are_written_as_orjson_writes_them(kb: KnowledgeBase) -> None:
    rng = random.Random(21)
    floats = [struct.unpack("d", struct.pack("Q", rng.getrandbits(64)))[0] for _ in range(2000)]
    floats += [rng.random() * 10.0 ** rng.randint(-9, 20) for _ in range(2000)]
    floats += [10.0 ** e for e in range(-30, 30)] + [1.5 * 10.0 ** e for e in range(-30, 30)]
    floats = [f for f in floats if math.isfinite(f)]
    for at in range(0, len(floats), 250):
        chunk = floats[at:at + 250]
        query = "X = [" + ", ".join(prolog_text.number(f) for f in chunk) + "]"
        assert kb.ask(query)["solutions"] == [{"X": chunk}]  # the floats read back as they are
        assert kb.try_ask(Ask(query), as_json=True) == orjson.dumps({"solutions": [{"X": chunk}], "truth": "true"})


def test_json_answers_of_a_batch_keep_their_errors_and_limits() -> None:
    # An answer of 20000 numbers (108 kB) passes the 64 KiB limit in a few ms: well inside the
    # time limit on a loaded machine, where 200000 numbers against 1 MiB took more than 0.5 s.
    base = KnowledgeBase(time_limit=0.5, max_answer_bytes=1 << 16)
    try:
        replies = base.ask_each([Ask("X = 1"), Ask("triple(a, p"), Ask("numlist(1, 20000, L)"),
                                 Ask("X = " + "[" * 900 + "a" + "]" * 900), Ask("length(L, 3000000)"),
                                 Ask("X = \"last\"")], as_json=True)
        assert replies[0] == b'{"solutions":[{"X":1}],"truth":"true"}'
        assert [r.type for r in replies[1:5]] == ["syntax_error", "resource_error", "resource_error",
                                                  "time_limit_exceeded"]
        assert "65536 bytes" in replies[2].message and "deeper" in replies[3].message
        assert replies[5] == b'{"solutions":[{"X":"last"}],"truth":"true"}'
    finally:
        base.close()


# The autoload/2 declarations of every module loaded, whose files are not loaded yet: each would
# load inside the first ask that calls it, under that ask's time limit.
PENDING_AUTOLOADS = """
from tracekb.kb import KnowledgeBase
from pyswip import Prolog
with KnowledgeBase() as kb:
    assert kb.ask("true")["truth"] == "true"
    pending = list(Prolog.query(
        "findall(M-F, (current_module(M), current_predicate(M:'$autoload'/3), M:'$autoload'(F, _, _), "
        "\\\\+ (absolute_file_name(F, P, [file_type(prolog), access(read), file_errors(fail)]), "
        "source_file(P))), L), length(L, N)"))
    print(pending[0]["N"])
"""


def test_no_library_helper_is_left_to_load_inside_an_ask() -> None:
    # A time limit's signal during such a load left solution_sequences:empty_nb_set/1 undefined
    # for the life of a server: every plan question failed with existence_error after it.
    run = subprocess.run([sys.executable, "-c", PENDING_AUTOLOADS], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split()[-1] == "0"
