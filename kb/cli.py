"""The `tracekb` command line."""

from __future__ import annotations

import argparse
import json
import os
import sys

from .errors import QueryError


def _open(args: argparse.Namespace):
    from .knowledge_base import KnowledgeBase

    return KnowledgeBase(data_dir=None if args.memory else args.data, ontologies=args.ontology)


def _store_options(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--data", default="data", help="data directory (default: ./data)")
    where.add_argument("--memory", action="store_true", help="keep everything in memory")
    parser.add_argument("--ontology", action="append", default=[], metavar="FILE", help="load an ontology file")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tracekb", description="TraceKB knowledge service")
    commands = parser.add_subparsers(dest="command", required=True)

    ask = commands.add_parser("ask", help="run kb_call(QUERY) and print the JSON answer")
    ask.add_argument("query")
    ask.add_argument("--limit", type=int, default=100)
    ask.add_argument("--as-of", dest="as_of", help="Unix seconds or RFC 3339 time")
    ask.add_argument("--explain", action="store_true")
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

    repl = commands.add_parser("repl", help="the auditor's Prolog top level (read-only)")
    source = repl.add_mutually_exclusive_group()
    source.add_argument("--url", help="a running service, e.g. http://127.0.0.1:8000")
    source.add_argument("--data", help="a data directory, opened read-only")
    repl.add_argument("--token", default=os.environ.get("TRACEKB_TOKEN"), help="bearer token (or TRACEKB_TOKEN)")

    args = parser.parse_args(argv)
    if args.command == "repl":
        from client.repl import main as run_repl

        if args.url and not args.token:
            print("tracekb: repl --url needs --token (or TRACEKB_TOKEN)", file=sys.stderr)
            return 2
        try:
            return run_repl(args.url, args.token, args.data)
        except QueryError as exc:
            print(f"tracekb: {exc.type}: {exc.message}", file=sys.stderr)
            return 1
    if args.command == "serve":
        from service.server import serve as run_service

        try:
            return run_service(None if args.memory else args.data, args.host, args.port, args.ontology,
                               args.rules, args.max_body_bytes, args.time_limit)
        except (QueryError, OSError) as exc:
            print(f"tracekb: {exc}", file=sys.stderr)
            return 1
    try:
        kb = _open(args)
        try:
            if args.command == "ask":
                as_of = args.as_of
                if as_of is not None:
                    try:
                        as_of = float(as_of)
                    except ValueError:
                        pass
                result = kb.ask(args.query, limit=args.limit, as_of=as_of, explain=args.explain)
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


def run() -> None:
    """Console entry point.

    Exits with os._exit once the store is closed: libswipl's own exit hook
    would otherwise print a warning about the engine thread after the
    command's one line of output.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    run()
