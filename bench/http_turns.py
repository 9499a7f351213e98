"""HTTP A/B of worktrees in turns, on loopback: the floor and each variant's service up at once.

`python -m bench.http_turns [--rounds R] [--seconds S] [--connections C] NAME=WORKTREE[:VAR=VALUE][::ARGS] ...`
starts `WORKTREE/.venv/bin/tracekb serve --memory ARGS` for each variant (ARGS split at spaces,
e.g. `off=.::--busy-poll-us 0`; with the environment variable VAR=VALUE when given), holding
the 10,000 facts of `bench.http`, and `bench.http`'s floor server, then gives each in turn a
single-connection wrk load and then a C-connection one, S seconds each, the order reversed
every other round. On a machine shared with other work, a busy spell thus hits every variant
of a round, where `bench.http` run in two worktrees one after the other puts minutes between
them. It prints, per variant, the medians of the single-connection p50, of its excess over the
floor's in the same round, and of the asks/s at C connections and their ratio to the floor's in
the same round, with each round's ratio.
"""

from __future__ import annotations

import argparse
import os
import secrets
import statistics
import subprocess
from pathlib import Path
from typing import Any

from bench import http


def start_variant(token: str, worktree: Path, env: str, args: list[str]) -> tuple[str, subprocess.Popen]:
    """`tracekb serve --memory ARGS` of `worktree`, with `env` (`VAR=VALUE`, or empty) set for it."""
    saved = dict(os.environ)
    try:
        if env:
            name, _, value = env.partition("=")
            os.environ[name] = value
        http.TRACEKB = worktree / ".venv" / "bin" / "tracekb"
        return http.start_tracekb(token, "--memory", *args)
    finally:
        os.environ.clear()
        os.environ.update(saved)


def run(variants: list[str], rounds: int, seconds: float, connections: int) -> dict[str, dict[str, list[float]]]:
    token = secrets.token_urlsafe(16)
    servers: dict[str, tuple[str, subprocess.Popen]] = {}
    try:
        for spec in variants:
            name, _, rest = spec.partition("=")
            rest, _, args = rest.partition("::")
            tree, _, env = rest.partition(":")
            servers[name] = start_variant(token, Path(tree), env, args.split())
        servers["floor"] = http.start_floor()
        figures: dict[str, dict[str, list[float]]] = {n: {"p50_ms": [], "per_second": []} for n in servers}
        for r in range(rounds):
            order = list(servers) if r % 2 == 0 else list(servers)[::-1]
            for load, conns in (("p50_ms", 1), ("per_second", connections)):
                for name in order:
                    figures[name][load].append(http.wrk(servers[name][0], token, conns, seconds, 0)[load])
        return figures
    finally:
        for _, process in servers.values():
            process.terminate()
            process.wait(timeout=30)


def report(figures: dict[str, Any], connections: int) -> str:
    floor = figures["floor"]
    lines = []
    for name, row in figures.items():
        excess = [1000 * (a - b) for a, b in zip(row["p50_ms"], floor["p50_ms"])]
        ratios = [a / b for a, b in zip(row["per_second"], floor["per_second"])]
        lines.append(f"{name:10} single p50 {statistics.median(row['p50_ms']):.3f} ms, "
                     f"{statistics.median(excess):.0f} us above the floor; {connections} connections "
                     f"{statistics.median(row['per_second']):,.0f} asks/s, {statistics.median(ratios):.3f} of the "
                     f"floor [{', '.join(f'{r:.2f}' for r in ratios)}]")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.http_turns", description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="+", metavar="NAME=WORKTREE[:VAR=VALUE][::ARGS]")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--connections", type=int, default=32)
    args = parser.parse_args()
    print(report(run(args.variants, args.rounds, args.seconds, args.connections), args.connections))


if __name__ == "__main__":
    main()
