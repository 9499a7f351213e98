"""The C bridge to SWI-Prolog (kb/engine/_swipl.c): text in and out, threads, engines."""

from __future__ import annotations

import threading

import pytest

from tracekb.kb import KnowledgeBase, prolog_text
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

