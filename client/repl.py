"""The auditor's Prolog top level: `tracekb repl --url URL --token T` or `--data DIR`.

It reads a query up to its full stop (`?- is_successful(A).`), prints each
solution as swipl does (`A = tracebot:Grasping_x1` and `;` for the next one,
Enter to stop), then the truth value, `unknown` included.  Commands:
`:why` explains the last query, `:as_of TIME` asks as of a past time (`:as_of
now` goes back), `:neems` lists the episodes, `:help`, `:quit`.  Input history
is kept in `~/.tracekb_history` (mode 0600); Tab completes prefixes and the class and
property names of the loaded ontologies.  The top level only asks: it never
tells, and with `--data` it opens the store read-only.
"""

from __future__ import annotations

import os
import re
import signal
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, Protocol

from prompt_toolkit import PromptSession
from prompt_toolkit.completion import Completer, Completion
from prompt_toolkit.history import FileHistory, History, InMemoryHistory
from rich.console import Console

from . import values
from .values import IRI, Term, TypedLiteral, from_json

HISTORY_NAME = ".tracekb_history"
PREFIXES = {
    "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
    "rdfs": "http://www.w3.org/2000/01/rdf-schema#",
    "owl": "http://www.w3.org/2002/07/owl#",
    "xsd": "http://www.w3.org/2001/XMLSchema#",
    "dul": "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#",
    "soma": "http://www.ease-crc.org/ont/SOMA.owl#",
    "tracebot": "http://www.semanticweb.org/smile/ontologies/2022/2/TraceBot#",
}
HELP = """\
Queries are kb_call goals ending in a full stop, e.g.  ?- is_action(A).
After a solution: ; (or space) for the next one, Enter to stop.
  :why            explain the last query's truth value
  :as_of TIME     ask as of a past time (Unix seconds, or RFC 3339 with its offset:
                  2026-12-13T09:00:00Z); :as_of now to go back
  :neems          list the episodes (NEEMs)
  :help           this text
  :quit           leave (or Ctrl-D)"""


class Asker(Protocol):
    """What the top level needs: an ask returning `truth`, decoded `solutions`, `explanation`."""

    def __call__(self, query: str, *, limit: int, as_of: float | str | None, explain: bool) -> dict[str, Any]: ...


def compact(iri: str) -> str:
    """An IRI as prefix:Local where a known prefix fits, quoted where Prolog needs it."""
    for prefix, ns in PREFIXES.items():
        if iri.startswith(ns) and len(iri) > len(ns):
            return f"{prefix}:{quote_atom(iri[len(ns):])}"
    return quote_atom(iri)


def quote_atom(text: str) -> str:
    """text as Prolog writes an atom: bare when it can be, quoted otherwise."""
    if text and text[0].islower() and all(c.isalnum() or c == "_" for c in text):
        return text
    return values.atom(text)


def show(value: Any) -> str:
    """A reply value (as `client.values.from_json` decodes it) written back as Prolog."""
    if isinstance(value, IRI):
        return compact(value)
    if isinstance(value, TypedLiteral):
        return f"{quote_atom(value.value)}^^{compact(value.datatype)}"
    if isinstance(value, Term):
        return value.text
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return values.string(value)
    if isinstance(value, list):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return repr(value)


def show_item(item: dict[str, Any]) -> str:
    """One line of an explanation (its values still JSON-encoded)."""
    item = from_json(item)
    if "fact" in item or "negative_fact" in item:
        negative = "negative_fact" in item
        f = item["negative_fact" if negative else "fact"]
        since, until = item.get("valid", [0, "inf"])
        text = f"triple({show(f['s'])}, {show(f['p'])}, {show(f['o'])})"
        if negative:
            text = "\\+ " + text
        return f"{'refuted by' if negative else 'fact'}  {text}  valid [{since}, {until}]"
    if "closure" in item:
        c = item["closure"]
        return f"closed  all {show(c['p'])} values of {show(c['s'])} are known"
    key, value = next(iter(item.items()))
    return f"{key}  {value}"


class TermCompleter(Completer):
    """Completes prefixes and the prefixed names it was given."""

    def __init__(self, words: Iterable[str]) -> None:
        self.words = sorted(set(words) | {f"{p}:" for p in PREFIXES})

    def get_completions(self, document: Any, complete_event: Any) -> Iterable[Completion]:
        word = document.get_word_before_cursor(pattern=_WORD)
        if not word:
            return
        typed = word.replace("'", "")
        for candidate in self.words:
            if candidate.replace("'", "").startswith(typed) and candidate != word:
                yield Completion(candidate, start_position=-len(word))


_WORD = re.compile(r"[\w:']+")


def vocabulary(ask: Asker) -> list[str]:
    """Class and property names of the store, prefixed, for completion."""
    words: list[str] = []
    for query in ("is_class(X)", "is_property(X)"):
        try:
            reply = ask(query, limit=20_000, as_of=None, explain=False)
        except Exception:
            continue
        for solution in reply.get("solutions", []):
            value = solution.get("X")
            if isinstance(value, IRI):
                words.append(compact(value))
    return words


@dataclass
class TopLevel:
    """The read-eval-print loop, independent of where answers come from."""

    ask: Asker
    console: Console
    read_line: Callable[[str], str]
    read_key: Callable[[], str]
    as_of: float | str | None = None
    last_query: str | None = None
    limit: int = 1000
    pending: list[str] = field(default_factory=list)

    def run(self) -> None:
        self.console.print("TraceKB top level. :help for help, Ctrl-D to leave.")
        while True:
            try:
                line = self.read_line("?- " if not self.pending else "|    ")
            except EOFError:
                self.console.print()
                return
            except KeyboardInterrupt:
                self.pending.clear()
                continue
            if not self.pending and line.strip().startswith(":"):
                if self.command(line.strip()) is False:
                    return
                continue
            self.pending.append(line)
            text = "\n".join(self.pending).strip()
            if text.endswith("."):
                self.pending.clear()
                self.query(text)

    def command(self, line: str) -> bool:
        name, _, argument = line.partition(" ")
        argument = argument.strip()
        if name in (":quit", ":q", ":halt"):
            return False
        if name == ":help":
            self.console.print(HELP, markup=False)
        elif name == ":why":
            self.why()
        elif name == ":as_of":
            self.set_as_of(argument)
        elif name == ":neems":
            self.query("is_episode(E).", show_truth=False)
        else:
            self.console.print(f"unknown command {name}; :help lists them", style="red", markup=False)
        return True

    def set_as_of(self, argument: str) -> None:
        if argument in ("", "now"):
            self.as_of = None
            self.console.print("asking about now")
            return
        try:
            self.as_of = values.timestamp(argument)
        except ValueError as exc:  # refused now, not by every later query; the setting stays as it was
            self.console.print(f"ERROR: domain_error: {exc}", style="red", markup=False)
            return
        self.console.print(f"asking as of {argument}", markup=False)

    def query(self, text: str, show_truth: bool = True) -> None:
        self.last_query = text
        try:
            reply = self.ask(text, limit=self.limit, as_of=self.as_of, explain=False)
        except Exception as exc:  # the backend's one error type carries .type
            kind = getattr(exc, "type", type(exc).__name__)
            message = getattr(exc, "message", str(exc))
            self.console.print(f"ERROR: {kind}: {message}", style="red", markup=False)
            return
        self.print_answer(reply, show_truth)

    def print_answer(self, reply: dict[str, Any], show_truth: bool = True) -> None:
        solutions = [s for s in reply["solutions"] if s]
        truth = reply["truth"]
        for index, solution in enumerate(solutions):
            bindings = ",\n".join(f"{name} = {show(value)}" for name, value in solution.items())
            if index == len(solutions) - 1:
                self.console.print(bindings + ".", markup=False, highlight=False)
                return
            self.console.print(bindings + " ", end="", markup=False, highlight=False)
            key = self.read_key()
            if key in (";", " ", "n"):
                self.console.print(";")
                continue
            self.console.print(".")
            return
        if show_truth or not solutions:
            style = {"true": "green", "false": "red", "unknown": "yellow"}[truth]
            self.console.print(f"{truth}.", style=style, markup=False)

    def why(self) -> None:
        if self.last_query is None:
            self.console.print("no query yet", markup=False)
            return
        try:
            reply = self.ask(self.last_query, limit=self.limit, as_of=self.as_of, explain=True)
        except Exception as exc:
            self.console.print(f"ERROR: {getattr(exc, 'type', '')}: {getattr(exc, 'message', exc)}",
                               style="red", markup=False)
            return
        explanation = reply.get("explanation", {})
        self.console.print(f"{explanation.get('truth', reply['truth'])} because:", markup=False)
        for item in explanation.get("because", []) or [{"nothing": "no supporting or missing atoms"}]:
            self.console.print("  " + show_item(item), markup=False, highlight=False)


def read_key() -> str:
    """One key press from the terminal, without waiting for Enter."""
    import termios
    import tty

    fd = sys.stdin.fileno()
    if not os.isatty(fd):
        return sys.stdin.read(1)
    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        return sys.stdin.read(1)
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)


def http_asker(url: str, token: str) -> tuple[Asker, Callable[[], None]]:
    from .sync_client import KBClient

    kb = KBClient(url, token)

    def ask(query: str, *, limit: int, as_of: float | str | None, explain: bool) -> dict[str, Any]:
        result = kb.ask(query, limit=limit, as_of=as_of, explain=explain)
        reply: dict[str, Any] = {"truth": result.truth, "solutions": result.solutions}
        if result.explanation is not None:
            reply["explanation"] = result.explanation
        return reply

    return ask, kb.close


def local_asker(data: str) -> tuple[Asker, Callable[[], None]]:
    from kb import KnowledgeBase

    kb = KnowledgeBase(data_dir=data, read_only=True)

    def ask(query: str, *, limit: int, as_of: float | str | None, explain: bool) -> dict[str, Any]:
        reply = kb.ask(query, limit=limit, as_of=as_of, explain=explain)
        reply["solutions"] = [{k: from_json(v) for k, v in s.items()} for s in reply["solutions"]]
        return reply

    return ask, kb.close


def private_history(path: Path) -> History:
    """The input history in `path`, mode 0600 (it holds every query typed), also when an older
    version made it readable by others; in memory only when the file cannot be written."""
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600))
        os.chmod(path, 0o600)
    except OSError as exc:
        print(f"tracekb: input history not kept: {exc}", file=sys.stderr)
        return InMemoryHistory()
    return FileHistory(str(path))


def _leave(signum: int, frame: FrameType | None) -> None:
    # SystemExit, because asyncio (under prompt_toolkit) swallows other exceptions of a handler.
    raise SystemExit(0)


def main(url: str | None, token: str | None, data: str | None) -> int:
    """Runs the top level against a service (url, token) or a data directory.

    SIGTERM leaves it as Ctrl-D does (the store closed, the terminal restored), with exit code 0."""
    ask, close = http_asker(url, token or "") if url else local_asker(data or "data")
    signal.signal(signal.SIGTERM, _leave)
    try:
        session: PromptSession[str] = PromptSession(history=private_history(Path.home() / HISTORY_NAME),
                                                    completer=TermCompleter(vocabulary(ask)),
                                                    complete_while_typing=False)
        TopLevel(ask=ask, console=Console(highlight=False), read_line=lambda p: session.prompt(p),
                 read_key=read_key).run()
    finally:
        close()
    return 0
