"""The auditor's Prolog top level: `tracekb repl --url URL --token T` or `--data DIR`.

It reads a query up to its full stop (`?- is_successful(A).`), prints each
solution as swipl does (`A = tracebot:Grasping_x1` and `;` for the next one,
Enter to stop, as swipl's keys), then the truth value, `unknown` included;
`halt.` leaves, as in swipl.  Commands: `:why` explains the last query with
the decisive atoms, grouped by rule, `:why all` with every missing atom (valid
and belief times as RFC 3339 UTC dates), `:as_of TIME` asks as of a past time
(`:as_of now` goes back), `:neems` lists the episodes with their label, begin,
state and counts, `:signatures ID` an episode's review signatures (printed name, meaning,
UTC time), `:help`, `:quit`.  A wrong token or URL is refused at start.  Input history
is kept in `~/.tracekb_history` (mode 0600); Tab completes prefixes and the class and
property names of the loaded ontologies.  The top level only asks: it never
tells, and with `--data` it opens the store read-only.
"""

from __future__ import annotations

import datetime as dt
import math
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
from ._http import Explain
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
Queries are kb_call goals ending in a full stop, e.g.  ?- is_action(A).  halt. leaves.
After a solution: ; (or n, r, space, Tab) for the next one, Enter (or c, a, .) to stop.
  :why            explain the last query's truth value: the decisive atoms, by rule
  :why all        the same with every atom the rule bodies miss
  :as_of TIME     ask as of a past time (Unix seconds, or RFC 3339 with its offset:
                  2026-12-13T09:00:00Z); :as_of now to go back
  :neems          list the episodes (NEEMs)
  :signatures ID  the review signatures of episode ID: printed name, meaning, time (UTC)
  :help           this text
  :quit           leave (or Ctrl-D)"""


class Asker(Protocol):
    """What the top level needs: an ask returning `truth`, decoded `solutions`, `explanation`."""

    def __call__(self, query: str, *, limit: int, as_of: float | str | None,
                 explain: Explain) -> dict[str, Any]: ...


#: The episodes as of a time, as `GET /neems` lists them (`iri`, `label`, `begin`, `state`, counts, ...).
Lister = Callable[[float | str | None], list[dict[str, Any]]]

#: An episode's review signatures (by its id), as `GET /neems/{id}/signatures` lists them.
Signatures = Callable[[str], list[dict[str, Any]]]

#: Keys at the "more?" prompt, as swipl's top level takes them.
NEXT_KEYS = (";", "n", "r", " ", "\t")
STOP_KEYS = ("\r", "\n", "c", "a", ".")
KEY_HELP = "Actions: ; (n, r, space, Tab) next solution, Enter (c, a, .) stop, h help"


@dataclass(frozen=True)
class Backend:
    """Where the top level's answers come from, and how to let go of it."""

    ask: Asker
    neems: Lister
    close: Callable[[], None]
    signatures: Signatures | None = None


def date(seconds: float | str | None) -> str:
    """A time (Unix seconds, "inf" for none) as an RFC 3339 UTC date; 0 is "since ever", inf "open"."""
    if seconds is None or seconds == "inf" or (isinstance(seconds, float) and math.isinf(seconds)):
        return "open"
    if seconds == 0:
        return "since ever"
    try:
        return dt.datetime.fromtimestamp(float(seconds), dt.timezone.utc).isoformat().replace("+00:00", "Z")
    except (OverflowError, OSError, ValueError):
        return str(seconds)  # outside the calendar: the number itself


def outcome_counts(n: dict[str, Any]) -> str:
    """An episode's counts as `GET /neems` lists them, in the words the service uses (its
    `kb/neem/outcomes.py`): `5 actions: 4 succeeded, 1 failed; 2 verifications: 1 passed, 1 failed`."""
    actions, verifications = n.get("actions", 0), n.get("verifications", 0)
    words = ", ".join(f"{k} {w}" for w, k in (("succeeded", n.get("succeeded", 0)), ("failed", n.get("failed", 0))) if k)
    text = f"{actions} action{'' if actions == 1 else 's'}" + (f": {words}" if words else "")
    if verifications:
        verdicts = ", ".join(f"{k} {w}" for w, k in (("passed", n.get("verifications_passed", 0)),
                                                     ("failed", n.get("verifications_failed", 0))) if k)
        text += f"; {verifications} verification{'' if verifications == 1 else 's'}" + (f": {verdicts}" if verdicts else "")
    return text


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
        text = f"triple({show(f['s'])}, {show(f['p'])}, {show(f['o'])})"
        if negative:
            text = "\\+ " + text
        return f"{'refuted by' if negative else 'fact'}  {text}  {times(item)}"
    if "closure" in item:
        c = item["closure"]
        return f"closed  all {show(c['p'])} values of {show(c['s'])} are known  {times(item)}"
    if "event" in item:
        begin, end = item.get("interval", [0, "inf"])
        return f"event  {show(item['event'])}  from {date(begin)} to {date(end)}"
    key, value = next(iter(item.items()))
    return f"{key}  {value}"


def times(item: dict[str, Any]) -> str:
    """An explanation item's valid time and, when it carries it, since when the KB believed it."""
    since, until = item.get("valid", [0, "inf"])
    text = f"valid [{date(since)}, {date(until)}]"
    if item.get("believed_since") is not None:
        text += f", believed since {date(item['believed_since'])}"
    return text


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
    """Class and property names of the store, prefixed, for completion.

    Raises what the asks raise: they are the top level's first, so a wrong token or an
    unreachable service is refused at start rather than found out as an empty completion."""
    words: list[str] = []
    for query in ("is_class(X)", "is_property(X)"):
        reply = ask(query, limit=20_000, as_of=None, explain=False)
        for solution in reply.get("solutions", []):
            value = solution.get("X")
            if isinstance(value, IRI):
                words.append(compact(value))
    return words


@dataclass
class TopLevel:
    """The read-eval-print loop, independent of where answers come from."""

    ask: Asker
    neems: Lister
    console: Console
    read_line: Callable[[str], str]
    read_key: Callable[[], str]
    as_of: float | str | None = None
    last_query: str | None = None
    limit: int = 1000
    pending: list[str] = field(default_factory=list)
    signatures: Signatures | None = None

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
                if re.fullmatch(r"halt\s*\.", text):  # as swipl's top level: leave
                    return
                self.query(text)

    def command(self, line: str) -> bool:
        name, _, argument = line.partition(" ")
        argument = argument.strip()
        if name in (":quit", ":q", ":halt"):
            return False
        if name == ":help":
            self.console.print(HELP, markup=False)
        elif name == ":why" and argument in ("", "all"):
            self.why(explain="all" if argument else True)
        elif name == ":as_of":
            self.set_as_of(argument)
        elif name == ":neems":
            self.list_neems()
        elif name == ":signatures":
            self.list_signatures(argument)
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

    def error(self, exc: Exception) -> None:
        """The backend's error (its one error type carries .type and .message) on one line."""
        kind = getattr(exc, "type", type(exc).__name__)
        message = getattr(exc, "message", str(exc))
        self.console.print(f"ERROR: {kind}: {message}", style="red", markup=False)

    def list_neems(self) -> None:
        try:
            listed = self.neems(self.as_of)
        except Exception as exc:
            self.error(exc)
            return
        if not listed:
            self.console.print("no episodes.", markup=False)
        for n in listed:
            label = values.string(n["label"]) if n.get("label") is not None else "(no label)"
            begin = "no begin" if n.get("begin") is None else "begin " + date(n["begin"])
            self.console.print(f"{compact(n['iri'])}  {label}  {begin}  {n.get('state', n.get('status'))}  "
                               f"{outcome_counts(n)}", markup=False, highlight=False)

    def list_signatures(self, id: str) -> None:
        """Each signature's manifestation (Part 11 §11.50): printed name and signer, meaning, time."""
        if self.signatures is None:
            self.console.print("signatures cannot be read here", style="red", markup=False)
            return
        if not id:
            self.console.print("usage: :signatures ID (an episode id, see :neems)", style="red", markup=False)
            return
        try:
            listed = self.signatures(id.split(":")[-1])
        except Exception as exc:
            self.error(exc)
            return
        if not listed:
            self.console.print("not signed.", markup=False)
        for s in listed:
            valid = "valid" if s.get("valid") else f"INVALID: {s.get('problem')}"
            self.console.print(f"{s['text']}  ({valid}; entry {s['tx']})", markup=False, highlight=False)

    def query(self, text: str) -> None:
        self.last_query = text
        try:
            reply = self.ask(text, limit=self.limit, as_of=self.as_of, explain=False)
        except Exception as exc:
            self.error(exc)
            return
        self.print_answer(reply)

    def more(self) -> bool:
        """Whether the user asks for the next solution; other keys get swipl's help, not lost."""
        while True:
            key = self.read_key()
            if key in NEXT_KEYS or key in STOP_KEYS:
                return key in NEXT_KEYS
            if key not in ("h", "?"):
                self.console.print(f"\nUnknown action: {key!r} (h for help)", markup=False, highlight=False)
            self.console.print(KEY_HELP + "\nAction? ", end="", markup=False, highlight=False)

    def print_answer(self, reply: dict[str, Any]) -> None:
        solutions = [s for s in reply["solutions"] if s]
        truth = reply["truth"]
        for index, solution in enumerate(solutions):
            bindings = ",\n".join(f"{name} = {show(value)}" for name, value in solution.items())
            if index == len(solutions) - 1:
                self.console.print(bindings + ".", markup=False, highlight=False)
                return
            self.console.print(bindings + " ", end="", markup=False, highlight=False)
            if self.more():
                self.console.print(";")
                continue
            self.console.print(".")
            return
        style = {"true": "green", "false": "red", "unknown": "yellow"}[truth]
        self.console.print(f"{truth}.", style=style, markup=False)

    def why(self, explain: Explain = True) -> None:
        if self.last_query is None:
            self.console.print("no query yet", markup=False)
            return
        try:
            reply = self.ask(self.last_query, limit=self.limit, as_of=self.as_of, explain=explain)
        except Exception as exc:
            self.error(exc)
            return
        explanation = reply.get("explanation", {})
        self.console.print(f"{explanation.get('truth', reply['truth'])} because:", markup=False)
        for line in why_lines(explanation.get("because", [])):
            self.console.print(line, markup=False, highlight=False)


def why_lines(items: list[dict[str, Any]]) -> list[str]:
    """The lines of `:why`: the items no rule needs, then, per rule in the order the explanation
    names them, the rule's label and its items."""
    if not items:
        return ["  nothing: no supporting or missing atoms"]
    by_rule: dict[str, list[dict[str, Any]]] = {}
    lines = []
    for item in items:
        if "rule" in item and len(item) > 1:
            by_rule.setdefault(str(item["rule"]), []).append({k: v for k, v in item.items() if k != "rule"})
        else:
            lines.append("  " + show_item(item))
    for rule, rule_items in by_rule.items():
        lines.append(f"  rule {rule}:")
        lines += ["    " + show_item(item) for item in rule_items]
    return lines


def read_key() -> str:
    """One key press from the terminal, without waiting for Enter.

    Exactly one character is taken from the descriptor: what was typed after it stays there
    for the next prompt.  Neither is typed-ahead input flushed (cbreak mode TCSANOW, not
    tty's default TCSAFLUSH), nor is it read into `sys.stdin`'s buffer, which prompt_toolkit
    never looks at."""
    import termios
    import tty

    fd = sys.stdin.fileno()
    tty_in = os.isatty(fd)
    old = termios.tcgetattr(fd) if tty_in else None
    try:
        if tty_in:
            tty.setcbreak(fd, termios.TCSANOW)
        data = os.read(fd, 1)
        while data and data[0] >= 0xC0 and len(data) < 4:  # the rest of a UTF-8 character
            try:
                return data.decode()
            except UnicodeDecodeError:
                data += os.read(fd, 1)
        return data.decode(errors="replace")
    finally:
        if old is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)


def http_backend(url: str, token: str) -> Backend:
    from .sync_client import KBClient

    kb = KBClient(url, token)

    def ask(query: str, *, limit: int, as_of: float | str | None, explain: Explain) -> dict[str, Any]:
        result = kb.ask(query, limit=limit, as_of=as_of, explain=explain)
        reply: dict[str, Any] = {"truth": result.truth, "solutions": result.solutions}
        if result.explanation is not None:
            reply["explanation"] = result.explanation
        return reply

    return Backend(ask, kb.neems, kb.close, lambda id: kb.signatures(id)["signatures"])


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


def main(backend: Backend, url: str | None = None) -> int:
    """Runs the top level against `backend`: `http_backend(url, token)` for a service; the
    `tracekb` command builds one on a data directory (`tracekb repl --data`), which needs the engine.

    SIGTERM leaves it as Ctrl-D does (the store closed, the terminal restored), with exit code 0.
    A service that refuses the token, or cannot be reached, ends it at once: one line, exit 1."""
    from .errors import KBError

    signal.signal(signal.SIGTERM, _leave)
    try:
        try:
            words = vocabulary(backend.ask)
        except KBError as exc:
            print(f"tracekb: {url or 'repl'}: {exc.type}: {exc.message}", file=sys.stderr)
            return 1
        session: PromptSession[str] = PromptSession(history=private_history(Path.home() / HISTORY_NAME),
                                                    completer=TermCompleter(words), complete_while_typing=False)
        TopLevel(ask=backend.ask, neems=backend.neems, signatures=backend.signatures, console=Console(highlight=False),
                 read_line=lambda p: session.prompt(p), read_key=read_key).run()
    finally:
        backend.close()
    return 0


def run(argv: list[str] | None = None) -> int:
    """`tracekb-repl --url URL [--token T]`: the top level over HTTP, for a client-only install."""
    import argparse

    parser = argparse.ArgumentParser(prog="tracekb-repl", description="the auditor's Prolog top level (read-only)")
    parser.add_argument("--url", default="http://127.0.0.1:8000", help="the service (default http://127.0.0.1:8000)")
    parser.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"), help="bearer token (or TRACEKB_TOKEN)")
    args = parser.parse_args(argv)
    if not args.token:
        print("tracekb-repl: needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
        return 2
    return main(http_backend(args.url, args.token), args.url)
