"""Several asks in one crossing of the bridge: `KnowledgeBase.ask_each` and the service's ask
thread, which batches the asks waiting for it."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Iterator

import pytest

from tracekb.kb import Ask, KnowledgeBase, QueryError
from tracekb.service.asker import Asker

ASKS = [
    Ask("triple(s1, p, X)"),
    Ask("triple(s1, p, o1)", explain=True),
    Ask("triple(nobody, p, X)"),
    Ask("foo("),                                   # syntax error, in its place
    Ask("triple(s2, p, X)", limit=-1),             # refused in Python, in its place
    Ask("triple(s2, p, X)", limit=0),
    Ask('X = "quote \\" and \\\\ backslash"'),
    Ask("nosuch(X)"),
    Ask("triple(s3, p, X)", as_of=0),
]


@pytest.fixture(scope="module")
def kb() -> Iterator[KnowledgeBase]:
    with KnowledgeBase(time_limit=0.5) as base:
        base.tell("[" + ", ".join(f"triple(s{i}, p, o{i})" for i in range(10)) + "]")
        yield base


def one_by_one(kb: KnowledgeBase, ask: Ask) -> dict | tuple[str, str]:
    try:
        return normal(kb.ask(ask.query, ask.limit, ask.as_of, ask.explain))
    except QueryError as error:
        return error.type, error.message


def normal(result: dict | QueryError) -> dict | tuple[str, str]:
    if isinstance(result, QueryError):
        return result.type, result.message
    if "explanation" in result:  # belief times differ by nothing but are floats: compare the shape
        result = {**result, "explanation": result["explanation"]["truth"]}
    return result


def test_ask_each_answers_as_ask_does_in_order(kb: KnowledgeBase) -> None:
    expected = [one_by_one(kb, ask) for ask in ASKS]
    assert [normal(r) for r in kb.ask_each(ASKS)] == expected
    assert expected[3][0] == "syntax_error" and expected[4][0] == "type_error"
    assert expected[7][0] == "existence_error"
    assert kb.ask_each([]) == []


def test_ask_each_gives_each_ask_its_own_time_limit(kb: KnowledgeBase) -> None:
    start = time.monotonic()
    results = kb.ask_each([Ask("between(1, inf, X), X < 0"), Ask("triple(s4, p, X)"),
                           Ask("between(1, inf, X), X < 0")])
    assert time.monotonic() - start < 60  # hung, not slow: the machine may be loaded
    assert [r.type if isinstance(r, QueryError) else r["truth"] for r in results] == \
        ["time_limit_exceeded", "true", "time_limit_exceeded"]


def test_the_ask_thread_batches_concurrent_asks_and_answers_each(kb: KnowledgeBase,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    expected = [one_by_one(kb, ask) for ask in ASKS] * 20
    batches: list[int] = []
    real = kb.ask_each

    def slow_ask_each(asks: list[Ask], as_json: bool = False) -> list:
        batches.append(len(asks))
        time.sleep(0.02)  # the bridge is busy: the asks sent meanwhile queue behind it
        return real(asks, as_json=as_json)

    monkeypatch.setattr(kb, "ask_each", slow_ask_each)
    asker = Asker(kb)

    async def all_at_once() -> list:
        return await asyncio.gather(*(asker.ask(ask) for ask in ASKS * 20), return_exceptions=True)

    try:
        results = asyncio.run(all_at_once())
    finally:
        asker.close()
    assert [normal(r) for r in results] == expected
    assert sum(batches) == len(expected)
    assert max(batches) > 1, batches


def test_a_failing_batch_fails_each_of_its_asks(kb: KnowledgeBase, monkeypatch: pytest.MonkeyPatch) -> None:
    def closed(asks: list[Ask], as_json: bool = False) -> list:
        raise QueryError("permission_error", "the knowledge base is closed")

    monkeypatch.setattr(kb, "ask_each", closed)
    asker = Asker(kb)

    async def ask_twice() -> list:
        return await asyncio.gather(asker.ask(Ask("true")), asker.ask(Ask("fail")), return_exceptions=True)

    try:
        results = asyncio.run(ask_twice())
    finally:
        asker.close()
    assert [r.type for r in results] == ["permission_error", "permission_error"]


def run_asks(asker: Asker, asks: list[Ask]) -> list:
    async def each_in_turn() -> list:
        results = []
        for ask in asks:
            try:
                results.append(normal(await asker.ask(ask)))
            except QueryError as error:
                results.append((error.type, error.message))
            await asyncio.sleep(0)  # the loop's turn, as between two requests
        return results

    try:
        return asyncio.run(each_in_turn())
    finally:
        asker.close()


def test_inline_asks_answer_as_ask_does_without_the_ask_thread(kb: KnowledgeBase,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    expected = [one_by_one(kb, ask) for ask in ASKS]
    crossed: list[Ask] = []
    real = kb.ask_each
    monkeypatch.setattr(kb, "ask_each", lambda asks, as_json=False: crossed.extend(asks) or real(asks, as_json=as_json))
    assert run_asks(Asker(kb, inline_limit=0.2), ASKS) == expected
    assert crossed == []  # each was answered on the loop's thread


def test_an_ask_longer_than_the_inline_limit_goes_on_on_the_ask_thread(kb: KnowledgeBase,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    # Counting to 20,000 takes longer than 1 ms on any machine, and far less than 20 s.
    slow = Ask("between(1, 20000, X), X < 0", time_limit=20.0)
    crossed: list[Ask] = []
    real = kb.ask_each
    monkeypatch.setattr(kb, "ask_each", lambda asks, as_json=False: crossed.extend(asks) or real(asks, as_json=as_json))
    forever = Ask("between(1, inf, X), X < 0")
    results = run_asks(Asker(kb, inline_limit=0.001), [slow, forever, Ask("triple(s1, p, X)")])
    assert results[0] == {"truth": "false", "solutions": []}
    assert results[1][0] == "time_limit_exceeded"  # the whole limit still holds
    assert results[2] == one_by_one(kb, Ask("triple(s1, p, X)"))
    assert [ask.query for ask in crossed] == [slow.query, forever.query]
    assert 0 < crossed[0].time_limit < 20.0 and 0 < crossed[1].time_limit < kb.time_limit  # the rest of each


def test_an_ask_waits_for_the_ask_thread_while_another_request_holds_the_bridge(
        kb: KnowledgeBase, monkeypatch: pytest.MonkeyPatch) -> None:
    crossed: list[Ask] = []
    real = kb.ask_each
    monkeypatch.setattr(kb, "ask_each", lambda asks, as_json=False: crossed.extend(asks) or real(asks, as_json=as_json))
    asker = Asker(kb, inline_limit=0.2)

    async def ask_while_busy() -> dict:
        held, release = threading.Event(), threading.Event()

        def hold() -> None:
            with kb._bridge.exclusive():
                held.set()
                release.wait(30)

        holder = threading.Thread(target=hold)
        holder.start()
        held.wait(30)
        pending = asyncio.ensure_future(asker.ask(Ask("triple(s2, p, X)")))
        await asyncio.sleep(0.05)
        release.set()
        holder.join()
        return await pending

    try:
        assert normal(asyncio.run(ask_while_busy())) == one_by_one(kb, Ask("triple(s2, p, X)"))
    finally:
        asker.close()
    assert [ask.query for ask in crossed] == ["triple(s2, p, X)"]


def test_asks_that_arrive_together_go_to_the_ask_thread_after_the_first(kb: KnowledgeBase,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    asks = [Ask(f"triple(s{i}, p, X)") for i in range(5)]
    crossed: list[Ask] = []
    real = kb.ask_each
    monkeypatch.setattr(kb, "ask_each", lambda batch, as_json=False: crossed.extend(batch) or real(batch, as_json=as_json))
    asker = Asker(kb, inline_limit=0.2)

    async def together_then_alone() -> list:
        results = await asyncio.gather(*(asker.ask(ask) for ask in asks))
        await asyncio.sleep(0)
        return [*results, await asker.ask(asks[0])]  # nothing waits any more: inline again

    try:
        results = asyncio.run(together_then_alone())
    finally:
        asker.close()
    assert [normal(r) for r in results] == [one_by_one(kb, ask) for ask in [*asks, asks[0]]]
    assert [ask.query for ask in crossed] == [ask.query for ask in asks[1:]]  # the first and the last inline
