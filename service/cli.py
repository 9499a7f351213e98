"""The `tracekb` command line: the composition root, which alone wires every wing together.

Each subcommand imports the wing it runs when it runs, so `tracekb verify` loads no Prolog.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tracekb.kb.errors import QueryError, TraceKBError

from .auth import ROLES
from .busy_poll import DEFAULT_WINDOW_US, MAX_WINDOW_US

if TYPE_CHECKING:
    from tracekb.client.repl import Backend


def _open(args: argparse.Namespace):
    """The store of ask, tell or untell; ask opens a data directory read-only."""
    from tracekb.kb.engine.knowledge_base import KnowledgeBase

    if args.memory:
        return KnowledgeBase(ontologies=args.ontology)
    return KnowledgeBase(data_dir=args.data, ontologies=args.ontology, read_only=args.command == "ask",
                         store=args.store)


STORE_HELP = ("keep the journal and its checkpoints in this PostgreSQL database, postgresql://USER@HOST/DB "
              "(default: TRACEKB_STORE, else journal.sqlite in --data); a password is better in "
              "PGPASSWORD or ~/.pgpass than in the URL")


def _journal_store(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--store", metavar="URL", default=os.environ.get("TRACEKB_STORE") or None, help=STORE_HELP)


_UNITS = {"s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0}


def duration(text: str) -> float:
    """`--archive-after`: seconds, or a number with a unit `s`, `m`, `h` or `d` (`7d`, `12h`, `0`)."""
    number, unit = (text[:-1], text[-1]) if text[-1:] in _UNITS else (text, "s")
    try:
        seconds = float(number) * _UNITS[unit]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a duration: {text!r} (e.g. 7d, 12h, 30m, 90s, 0)") from None
    if not seconds >= 0 or seconds == float("inf"):
        raise argparse.ArgumentTypeError(f"not a duration: {text!r} (a finite number of seconds >= 0)")
    return seconds


def _store_options(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--data", default="data", help="data directory (default: ./data)")
    where.add_argument("--memory", action="store_true", help="keep everything in memory")
    parser.add_argument("--ontology", action="append", default=[], metavar="FILE", help="load an ontology file")
    _journal_store(parser)


def _admin_actions(parser: argparse.ArgumentParser, url: str, token: str | None
                   ) -> Callable[[str, str], argparse.ArgumentParser]:
    """A maker of `parser`'s subcommands that talk to a running service as an admin (`--url`,
    `--token`): what `tokens` and `signers` share."""
    actions = parser.add_subparsers(dest="action", required=True)

    def action(name: str, help_text: str) -> argparse.ArgumentParser:
        sub = actions.add_parser(name, help=help_text)
        sub.add_argument("--url", default=url, help=f"the service (default {url})")
        sub.add_argument("--token", default=token, help="an admin's bearer token (or TRACEKB_TOKEN)")
        return sub

    return action


def _tokens_parser(commands: argparse._SubParsersAction, url: str, token: str | None) -> None:  # type: ignore[type-arg]
    """Adds `tokens` and its subcommands (client/token_admin.py runs them)."""
    tokens = commands.add_parser("tokens", help="list, create, revoke or rotate tokens (through a running service)")
    action = _admin_actions(tokens, url, token)

    action("list", "every token, revoked ones too, as JSON (never a secret)")
    create = action("create", "a new token; prints its secret")
    create.add_argument("name")
    create.add_argument("--role", required=True, choices=ROLES)
    create.add_argument("--expires-in", type=int, metavar="SECONDS", help="it expires this many seconds from now")
    create.add_argument("--reason", help="why; journaled")
    revoke = action("revoke", "revoke a token: refused from the next request on")
    revoke.add_argument("name")
    revoke.add_argument("--reason", required=True, help="why; journaled")
    rotate = action("rotate", "a new secret for a token (same name and role); prints it, the old one is refused at once")
    rotate.add_argument("name")
    rotate.add_argument("--expires-in", type=int, metavar="SECONDS", help="the new secret expires this many seconds "
                                                                        "from now (default: as before)")
    rotate.add_argument("--reason", help="why; journaled")


def _signers_parser(commands: argparse._SubParsersAction, url: str, token: str | None) -> None:  # type: ignore[type-arg]
    """Adds `signers` and its subcommands (client/signer_admin.py runs them)."""
    signers = commands.add_parser("signers", help="list, create, disable or unlock signers, or change a signing "
                                                  "password (through a running service)")
    action = _admin_actions(signers, url, token)

    action("list", "every signer, disabled ones too, as JSON (never a password)")
    create = action("create", "a signer; the password is asked for (or read from stdin)")
    create.add_argument("signer", help="the signer's id")
    create.add_argument("--name", required=True, help="the printed name shown with each signature")
    create.add_argument("--reason", help="why; journaled")
    for name, text in (("disable", "disable a signer for good"), ("unlock", "unlock a signer locked after failures")):
        sub = action(name, text)
        sub.add_argument("signer")
        sub.add_argument("--reason", required=True, help="why; journaled")
    password = action("password", "change a signing password (the current one, then the new one)")
    password.add_argument("signer")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tracekb", description="TraceKB knowledge service")
    commands = parser.add_subparsers(dest="command", required=True)

    ask = commands.add_parser("ask", help="run kb_call(QUERY) and print the JSON answer (--data is only read)")
    ask.add_argument("query")
    ask.add_argument("--limit", type=int, default=100)
    ask.add_argument("--as-of", dest="as_of", help="Unix seconds or an RFC 3339 time with its offset (...Z, ...+01:00)")
    ask.add_argument("--explain", nargs="?", const=True, default=False, choices=["all"],
                     help="add why: the decisive atoms; --explain all: every missing atom")
    _store_options(ask)

    for name, help_text in (("tell", "run kb_project(QUERY) durably"), ("untell", "run kb_unproject(QUERY) durably")):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("query")
        sub.add_argument("--reason")
        _store_options(sub)

    serve = commands.add_parser("serve", help="start the HTTP service in the foreground")
    _store_options(serve)
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--rules", action="append", default=[], metavar="FILE", help="add a SWRL rule file")
    serve.add_argument("--max-body-bytes", type=int, default=1 << 20, help="larger bodies get 413 (default 1 MiB)")
    serve.add_argument("--time-limit", type=float, default=5.0, help="seconds per query (default 5)")
    serve.add_argument("--max-answer-bytes", type=int, default=64 << 20, metavar="N",
                       help="larger answers get 400 resource_error (default 64 MiB)")
    serve.add_argument("--gmp", action="store_true",
                       help="GMP mode: a change that ends a belief needs a reason (400 domain_error without)")
    serve.add_argument("--witness", metavar="DIR", help="also write every checkpoint into DIR, never rewriting a file")
    serve.add_argument("--checkpoint-every", type=int, default=1000, metavar="N",
                       help="sign a checkpoint every N journal entries (default 1000)")
    serve.add_argument("--checkpoint-interval", type=float, default=60.0, metavar="S",
                       help="or after S seconds with entries not yet covered (default 60)")
    serve.add_argument("--archive-after", type=duration, default=None, metavar="DURATION",
                       help="archive an episode this long after its end (e.g. 7d, 12h, 30m, 0): its facts leave "
                            "memory for the journal store's facts table; NEEM reads still answer (default never)")
    serve.add_argument("--replica-of", metavar="URL",
                       help="serve a read replica of the journal in this PostgreSQL database (the primary's, or a "
                            "hot standby of it): asks only, --data holds its tokens and the primary's audit.pub")
    serve.add_argument("--follow-interval", type=float, default=1.0, metavar="S",
                       help="a replica reads the journal at least every S seconds (default 1; at once when the "
                            "primary's notifications reach it)")
    serve.add_argument("--primary", metavar="URL", help="a replica: the primary service's URL, named in refusals")
    serve.add_argument("--cache", metavar="DIR",
                       help="a replica keeps its own snapshot here (mode 0700), so that a restart replays only the "
                            "entries after it (default a per-user cache directory, ~/.cache/tracekb/replica-...)")
    serve.add_argument("--busy-poll-us", type=int, default=DEFAULT_WINDOW_US, metavar="US",
                       help="after a reply, poll for the next request this many microseconds before sleeping: "
                            "a client that asks again within it is answered sooner; stops by itself for slower "
                            f"clients (default {DEFAULT_WINDOW_US}, at most {MAX_WINDOW_US}; 0: sleep at once)")
    serve.add_argument("--workers", type=int, default=1, metavar="N",
                       help="N processes on the port: one writes, the others answer asks from its journal "
                            "(default 1; needs --data)")

    verify = commands.add_parser("verify", help="verify the audit trail offline (journal, checkpoints, signatures, "
                                                "the facts table of archived episodes)")
    verify.add_argument("--data", help="data directory (default ./data unless --export is given)")
    verify.add_argument("--checkpoint", action="append", default=[], metavar="FILE",
                        help="also prove consistency with this checkpoint note (or directory of notes, e.g. a witness copy)")
    verify.add_argument("--export", metavar="FILE",
                        help="check a NEEM export: its content against its export signature, and its inclusion "
                             "proofs (exit 3 when no trusted key is given: internally consistent only)")
    verify.add_argument("--key", metavar="FILE",
                        help="the trusted verifier key (a copy of data/audit.pub); the default is --data's audit.pub")
    _journal_store(verify)

    backup = commands.add_parser("backup", help="copy a data directory consistently (also while it is served)")
    backup.add_argument("target", metavar="DIR", help="a new or empty directory (with --store it gets the journal "
                                                      "as journal.sqlite: a backup verifies without the server)")
    backup.add_argument("--data", default="data", help="data directory (default ./data)")
    _journal_store(backup)

    restore = commands.add_parser("restore", help="restore a backup into a new or empty data directory")
    restore.add_argument("backup", metavar="BACKUP", help="a directory written by tracekb backup")
    restore.add_argument("--data", required=True, help="the data directory to create")
    _journal_store(restore)

    migrate = commands.add_parser("migrate", help="move a data directory's journal into PostgreSQL, one way "
                                                  "(the root is verified before and after)")
    migrate.add_argument("--from", dest="source", required=True, metavar="DIR",
                         help="the data directory (stopped); it keeps its other files")
    migrate.add_argument("--to", dest="target", required=True, metavar="URL",
                         help="an empty PostgreSQL database, postgresql://USER@HOST/DB")

    commands.add_parser("tactile", help="tactile recordings and detectors (tracekb tactile -h)")  # see below

    report = commands.add_parser("report", help="write the audit report of an episode (one HTML page)")
    report.add_argument("neem", metavar="NEEM_ID", help="the episode's id (local name of its IRI), see GET /neems")
    report.add_argument("--html", required=True, metavar="FILE", help="where to write the page")
    report_source = report.add_mutually_exclusive_group()
    report_source.add_argument("--data", default="data", help="data directory, opened read-only (default ./data)")
    report_source.add_argument("--url", help="or a running service, e.g. http://127.0.0.1:8000")
    report.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"), help="bearer token for --url (or TRACEKB_TOKEN)")
    report.add_argument("--explain", default=True, choices=["all"],
                        help="all: every atom the feasibility rules miss, not only the decisive ones")
    _journal_store(report)

    repl = commands.add_parser("repl", help="the auditor's Prolog top level (read-only)")
    source = repl.add_mutually_exclusive_group()
    source.add_argument("--url", help="a running service, e.g. http://127.0.0.1:8000")
    source.add_argument("--data", help="a data directory, opened read-only")
    repl.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"), help="bearer token (or TRACEKB_TOKEN)")
    _journal_store(repl)

    ros = commands.add_parser("ros", help="serve KnowRob's rosprolog services and tracekb/ask, tell, untell (ROS 1)")
    ros_source = ros.add_mutually_exclusive_group()
    ros_source.add_argument("--data", help="data directory (default ./data)")
    ros_source.add_argument("--memory", action="store_true", help="keep everything in memory")
    ros_source.add_argument("--url", help="or a running service, e.g. http://127.0.0.1:8000")
    ros.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"), help="bearer token for --url (or TRACEKB_TOKEN)")
    _journal_store(ros)
    ros.add_argument("--namespace", default="/rosprolog", help="of the rosprolog services (default /rosprolog)")
    ros.add_argument("--ontology", action="append", default=[], metavar="FILE", help="load an ontology file")
    ros.add_argument("--rules", action="append", default=[], metavar="FILE", help="add a SWRL rule file")
    ros.add_argument("--read-only", action="store_true", help="an auditor's node: asks only, tell and untell refused")
    ros.add_argument("--limit", type=int, default=1000, help="solutions per query at most (default 1000)")
    ros.add_argument("--time-limit", type=float, default=5.0, help="seconds per query with --data (default 5)")
    ros.add_argument("--name", default="tracekb", help="the ROS node name (default tracekb)")
    ros.add_argument("--skills", metavar="FILE", help="trace (and gate) the robot's actions of this YAML file (docs/ros.md)")
    ros.add_argument("--tactile", choices=("clamp", "needle"), help="bridge tactile segments over topics to this detector (needs --url)")
    ros.add_argument("--sensor", action="append", default=[], metavar="ID", help="a tactile patch id, in PiezoBlock row order (default tactipatch-0)")
    ros.add_argument("--piezo-rate", type=float, default=10_000.0, metavar="HZ", help="the piezo samples' rate (default 10000)")

    check = commands.add_parser("check", help="run feasibility scenarios (YAML) and report; exit 1 if one fails")
    check.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="a scenario file (docs/checks.md)")
    check_store = check.add_mutually_exclusive_group()
    check_store.add_argument("--data", help="a data directory, which keeps what the scenarios tell "
                                            "(default: a fresh store in memory per scenario)")
    check_store.add_argument("--url", help="or a running service, which answers with its own ontologies and rules")
    check.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"),
                       help="a controller's bearer token for --url (or TRACEKB_TOKEN)")
    check.add_argument("--junit", metavar="FILE", help="also write the results as JUnit XML")
    _journal_store(check)
    check.add_argument("--time-limit", type=float, default=5.0, help="seconds per query (default 5)")

    _tokens_parser(commands, "http://127.0.0.1:8000", os.environ.get("TRACEKB_TOKEN"))
    _signers_parser(commands, "http://127.0.0.1:8000", os.environ.get("TRACEKB_TOKEN"))

    raw = sys.argv[1:] if argv is None else argv
    if raw[:1] == ["tactile"]:  # its own parser, so that `tracekb tactile -h` reaches it
        from tracekb.client.tactile.cli import main as run_tactile

        return run_tactile(raw[1:])
    args = parser.parse_args(argv)
    if getattr(args, "memory", False) and getattr(args, "store", None):
        print("tracekb: --store (or TRACEKB_STORE) keeps a journal, --memory keeps none: give --data with --store",
              file=sys.stderr)
        return 2
    if args.command in ("verify", "backup", "restore", "migrate"):
        return _audit_command(args)
    if args.command == "report":
        return _report_command(args)
    if args.command == "ros":
        return _ros_command(args)
    if args.command == "check":
        return _check_command(args)
    if args.command == "tokens":
        from tracekb.client.token_admin import run as run_tokens

        return run_tokens(args)
    if args.command == "signers":
        from tracekb.client.signer_admin import run as run_signers

        return run_signers(args)
    if args.command == "repl":
        from tracekb.client.repl import http_backend, main as run_repl

        if args.url and not args.token:
            print("tracekb: repl --url needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
            return 2
        try:
            backend = http_backend(args.url, args.token) if args.url else _local_repl_backend(args.data, args.store)
            return run_repl(backend, args.url)
        except QueryError as exc:
            print(f"tracekb: {exc.type}: {exc.message}", file=sys.stderr)
            return 1
    if args.command == "serve":
        return _serve_command(args)
    if args.command == "ask" and args.ontology and not args.memory:
        print("tracekb: ask only reads --data, so it cannot load --ontology; use --memory, "
              "or load the ontology with tell or serve", file=sys.stderr)
        return 2
    try:
        kb = _open(args)
        try:
            if args.command == "ask":
                result = kb.ask(args.query, limit=args.limit, as_of=args.as_of, explain=args.explain)
            elif args.command == "tell":
                result = kb.tell(args.query, reason=args.reason)
            else:
                result = kb.untell(args.query, reason=args.reason)
        finally:
            kb.close()
    except QueryError as exc:
        print(f"tracekb: {exc.type}: {exc.message}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2))
    return 0


def _serve_command(args: argparse.Namespace) -> int:
    """`serve`: one process, a read replica (`--replica-of`), or `--workers N` processes (`service.workers`)."""
    problem = _replica_problem(args)
    if problem is not None:
        print(f"tracekb: serve: {problem}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print("tracekb: serve: --workers must be at least 1", file=sys.stderr)
        return 2
    if not 0 <= args.busy_poll_us <= MAX_WINDOW_US:
        print(f"tracekb: serve: --busy-poll-us must be from 0 to {MAX_WINDOW_US} (10 ms)", file=sys.stderr)
        return 2
    if args.workers > 1 and args.memory:
        print("tracekb: serve: --workers needs --data, not --memory: the readers follow the writer's journal",
              file=sys.stderr)
        return 2
    if args.workers > 1 and args.replica_of:
        print("tracekb: serve: --workers runs a writer: a --replica-of replica has none", file=sys.stderr)
        return 2
    options = dict(data=None if args.memory else args.data, host=args.host, port=args.port, ontologies=args.ontology,
                   rules=args.rules, max_body_bytes=args.max_body_bytes, time_limit=args.time_limit, gmp=args.gmp,
                   witness=args.witness, checkpoint_every=args.checkpoint_every,
                   checkpoint_interval=args.checkpoint_interval, max_answer_bytes=args.max_answer_bytes,
                   store=None if args.replica_of else args.store, archive_after=args.archive_after,
                   busy_poll=args.busy_poll_us / 1e6)
    try:
        if args.workers > 1:
            from .workers import serve_workers

            return serve_workers(args.workers, options)
        from .server import serve as run_service

        return run_service(**options, replica_of=args.replica_of, follow_interval=args.follow_interval,
                           primary=args.primary, cache=args.cache)
    except (TraceKBError, OSError) as exc:
        print(f"tracekb: {exc}", file=sys.stderr)
        return 1


def _replica_problem(args: argparse.Namespace) -> str | None:
    """Why `serve`'s replica options do not go together, or None."""
    from tracekb.kb.trail.store import is_url

    if args.replica_of is None:
        return "--follow-interval, --primary and --cache belong to --replica-of" if (
            args.follow_interval != 1.0 or args.primary or args.cache) else None
    if not is_url(args.replica_of):
        return "--replica-of takes the primary's postgresql:// URL"
    if args.memory:
        return "a replica needs --data: its tokens and the primary's audit.pub"
    if args.store and args.store != args.replica_of:
        return "--replica-of names the journal; give no other --store (or TRACEKB_STORE)"
    if args.ontology or args.rules:
        return "a replica loads no --ontology or --rules: the primary's journal has what it loaded"
    if args.witness:
        return "a replica signs no checkpoint: --witness belongs to the primary"
    if not args.follow_interval > 0:
        return "--follow-interval must be positive"
    if args.cache and Path(args.cache).resolve().is_relative_to(Path(args.data).resolve()):
        return "--cache must be outside --data: a replica writes nothing in its data directory"
    return None


def _audit_command(args: argparse.Namespace) -> int:
    """`verify`, `backup`, `restore`, `migrate`: one line on stdout when fine, one on stderr (exit 1) when not."""
    from tracekb.kb.trail import audit
    from tracekb.kb.trail.store import redact

    try:
        if args.command == "verify":
            return _verify(args)
        elif args.command == "backup":
            report = audit.backup(args.data, args.target, args.store)
            print(f"backed up {args.data} to {args.target}: {report.size} entries, root {report.root.hex()}")
        elif args.command == "restore":
            report = audit.restore(args.backup, args.data, args.store)
            print(f"restored {args.backup} into {args.data}: {report.size} entries, root {report.root.hex()}")
        else:
            report = audit.migrate(args.source, args.target)
            print(f"migrated the journal of {args.source} to {redact(args.target)}: {report.size} entries, "
                  f"root {report.root.hex()} before and after; serve it with --data {args.source} "
                  f"--store {redact(args.target)}")
    except (TraceKBError, OSError, ValueError) as exc:
        message = f"{exc.type}: {exc.message}" if isinstance(exc, QueryError) else str(exc)
        print(f"tracekb: {args.command}: {message}".replace("\n", " "), file=sys.stderr)
        return 1
    return 0


#: `verify --export` without a trusted key: the export is consistent with the key it carries itself.
UNTRUSTED = 3


def _verify(args: argparse.Namespace) -> int:
    """`verify`: exit 0 when verified against a trusted key, 1 when anything fails, and
    `UNTRUSTED` when an export was only checked against the key it carries itself."""
    from tracekb.kb.trail import audit
    from tracekb.kb.trail.checkpoints import parse_verifier_key, public_key_of

    data = args.data or (None if args.export else "data")
    trusted = parse_verifier_key(Path(args.key).read_text()) if args.key else None
    if data is not None and (trusted is not None or args.export):  # verify_store reads audit.pub itself
        own = public_key_of(Path(data))
        if trusted is not None and own != trusted:
            print(f"tracekb: verify: {data} is signed by another key than {args.key}", file=sys.stderr)
            return 1
        trusted = own
    lines = []
    if args.export:
        from tracekb.kb.neem.exports import verify_file

        try:
            found, problems = verify_file(args.export, trusted)
        except QueryError as exc:
            print(f"tracekb: {args.export}: {exc.message}", file=sys.stderr)
            return 1
        if problems:
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            print(f"tracekb: {args.export}: {problems[0]}{more}", file=sys.stderr)
            return 1
        what = (f"the {found.format} content of {args.export} is what its export signature signs, and its "
                f"{len(found.bundle['entries'])} inclusion proofs verify against the signed checkpoint")
        if trusted is None:
            print(f"internally consistent only, not verified: {what}, both by the key the export carries "
                  f"itself ({found.bundle['origin']}), which nothing vouches for; give --key FILE or --data DIR")
            return UNTRUSTED
        lines.append(f"ok: {what} of {found.bundle['origin']}")
    if data is not None:
        with tempfile.TemporaryDirectory(prefix="tracekb-verify-") as tmp:
            given = list(args.checkpoint)
            if args.export:  # the export's checkpoint must be one of this journal's trees
                note = Path(tmp) / f"{Path(args.export).name}.checkpoint"
                note.write_text(found.bundle["checkpoint"], encoding="utf-8")
                given.append(str(note))
            report = audit.verify_store(data, given, store=args.store)
        if not report.ok:
            print(f"tracekb: {report.summary()}", file=sys.stderr)
            return 1
        lines.append(report.summary())
    print("; ".join(lines))
    return 0


def _report_command(args: argparse.Namespace) -> int:
    """`report`: the page from a running service (--url) or a data directory opened read-only."""
    try:
        if args.url:
            from tracekb.client import KBClient, KBError

            if not args.token:
                print("tracekb: report --url needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
                return 2
            try:
                with KBClient(args.url, args.token) as client:
                    page = client.report(args.neem, explain=args.explain)
            except KBError as exc:
                print(f"tracekb: report: {exc}", file=sys.stderr)
                return 1
        else:
            from tracekb.kb.engine.knowledge_base import KnowledgeBase
            from tracekb.kb.neem.report import render

            kb = KnowledgeBase(data_dir=args.data, read_only=True, store=args.store)
            try:
                page = render(kb, args.neem, explain=args.explain)
            finally:
                kb.close()
        Path(args.html).write_text(page, encoding="utf-8")
    except QueryError as exc:
        print(f"tracekb: report: {exc.type}: {exc.message}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"tracekb: report: {exc}", file=sys.stderr)
        return 1
    print(f"wrote the report of {args.neem} to {args.html}")
    return 0


def _ros_command(args: argparse.Namespace) -> int:
    """`ros`: the node in the foreground, registered with the master of ROS_MASTER_URI."""
    if args.url and not args.token:
        print("tracekb: ros --url needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
        return 2
    if args.url and args.store:
        print("tracekb: ros --url: --store (or TRACEKB_STORE) belongs to the service (tracekb serve)", file=sys.stderr)
        return 2
    if args.url and (args.ontology or args.rules):
        print("tracekb: ros --url: --ontology and --rules belong to the service (tracekb serve)", file=sys.stderr)
        return 2
    if args.limit < 0:
        print("tracekb: ros: --limit must be a non-negative integer", file=sys.stderr)
        return 2
    if args.read_only and (args.skills or args.tactile):
        print("tracekb: ros: --skills and --tactile tell the KB; a --read-only node cannot", file=sys.stderr)
        return 2
    if args.tactile and not args.url:
        print("tracekb: ros: --tactile needs --url: a verdict's evidence is uploaded to the service", file=sys.stderr)
        return 2
    if not args.piezo_rate > 0:
        print("tracekb: ros: --piezo-rate must be positive", file=sys.stderr)
        return 2
    master = os.environ.get("ROS_MASTER_URI")
    if not master:
        print("tracekb: ros: ROS_MASTER_URI is not set (e.g. http://127.0.0.1:11311)", file=sys.stderr)
        return 2
    try:
        import rosgraph

        from .ros import node
    except ImportError as exc:
        print(f"tracekb: ros: ROS is not importable ({exc}); run make to install it", file=sys.stderr)
        return 1
    try:
        online = rosgraph.is_master_online(master)
    except ValueError:  # rosgraph's word for a URI it cannot parse
        print(f"tracekb: ros: ROS_MASTER_URI is not an http://host:port URI: {master}", file=sys.stderr)
        return 2
    if not online:
        print(f"tracekb: ros: no ROS master answers at {master}", file=sys.stderr)
        return 1
    from .ros.backends import BackendError, LocalBackend, RemoteBackend
    from .ros.skills import ConfigError, load_config

    try:
        skills = load_config(args.skills) if args.skills else None
    except ConfigError as exc:
        print(f"tracekb: ros: {exc}", file=sys.stderr)
        return 1
    tactile = None
    if args.tactile:
        tactile = node.TactileOptions(args.tactile, tuple(args.sensor or ["tactipatch-0"]), args.piezo_rate)
    role = "auditor" if args.read_only else "controller"
    try:
        if args.url:
            backend = RemoteBackend(args.url, args.token, args.time_limit, node=args.name)
        else:
            backend = LocalBackend(None if args.memory else (args.data or "data"), args.ontology, args.rules,
                                   actor=f"ros:{args.name}", role=role, read_only=args.read_only,
                                   time_limit=args.time_limit, store=args.store)
    except (BackendError, OSError) as exc:
        print(f"tracekb: ros: {exc}", file=sys.stderr)
        return 1
    try:
        return node.run(backend, args.namespace, args.limit, read_only=args.read_only, name=args.name,
                        skills=skills, tactile=tactile)
    except ConfigError as exc:
        print(f"tracekb: ros: {exc}", file=sys.stderr)
        return 1
    finally:
        backend.close()


def _check_command(args: argparse.Namespace) -> int:
    """`check`: every scenario file read and validated first, then each run on its store."""
    from . import check
    from .ros.backends import BackendError, LocalBackend, RemoteBackend
    from .scenario import Scenario, ScenarioError, load

    if args.url and not args.token:
        print("tracekb: check --url needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
        return 2
    if args.store and not args.data:
        print("tracekb: check: --store (or TRACEKB_STORE) keeps a journal beside a data directory: give --data",
              file=sys.stderr)
        return 2
    try:
        scenarios = [load(path) for path in args.scenarios]
    except ScenarioError as exc:
        print(f"tracekb: check: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"tracekb: check: cannot read {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2

    def open_backend(scenario: Scenario) -> tuple[LocalBackend | RemoteBackend, str | None]:
        if args.url:
            files = len(scenario.ontologies) + len(scenario.rules)
            note = f"the service's own ontologies and rules answer; the scenario's {files} files are not loaded"
            return RemoteBackend(args.url, args.token, args.time_limit), note if files else None
        return LocalBackend(args.data, [str(f) for f in scenario.ontologies], [str(f) for f in scenario.rules],
                            actor="tracekb check", role="controller", read_only=False,
                            time_limit=args.time_limit, store=args.store), None

    try:
        results = check.run_all(scenarios, open_backend)
    except (BackendError, OSError) as exc:
        print(f"tracekb: check: {exc}", file=sys.stderr)
        return 1
    check.report(results)
    if args.junit:
        check.junit(results, Path(args.junit))
    return 1 if any(result.failed for result in results) else 0


def run() -> None:
    """Console entry point.

    Exits with os._exit once the store is closed: libswipl's own exit hook
    would otherwise print a warning about the engine thread after the
    command's one line of output.
    """
    try:
        code = main()
    except SystemExit as exc:  # argparse's usage errors, uvicorn's start-up failures, a repl's SIGTERM
        code = exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    run()


def _local_repl_backend(data: str | None, store: str | None = None) -> Backend:
    """The REPL's backend on a data directory, opened read-only (`tracekb repl --data`)."""
    from tracekb.client.repl import Backend
    from tracekb.client.values import from_json
    from tracekb.kb import KnowledgeBase
    from tracekb.kb.neem import episodes

    kb = KnowledgeBase(data_dir=data or "data", read_only=True, store=store)

    def ask(query: str, *, limit: int, as_of: float | str | None, explain: bool | str) -> dict[str, Any]:
        reply = kb.ask(query, limit=limit, as_of=as_of, explain=explain)
        reply["solutions"] = [{k: from_json(v) for k, v in s.items()} for s in reply["solutions"]]
        return reply

    def signed(id: str) -> list[dict[str, Any]]:
        from tracekb.kb.neem import signatures

        return signatures.manifestations(kb, episodes.resolve(kb, id))

    return Backend(ask, lambda as_of: episodes.list_episodes(kb, as_of), kb.close, signed)
