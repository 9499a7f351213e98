"""A real PostgreSQL server for the tests of the PostgreSQL journal (`--store postgresql://...`).

Debian's server binaries (`make test` installs the `postgresql` package when they are missing):
`initdb` in a temporary directory, `postgres` on a free loopback port with its unix socket in
that directory, password (SCRAM) authentication, so the tests also see that no password leaks.
PostgreSQL refuses to run as root: as root (CI) the server runs as the `postgres` system user
(`setpriv`, which execs, so the process is the server itself); otherwise as the caller.
"""

from __future__ import annotations

import glob
import os
import pwd
import secrets
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import psycopg
from server import free_port

READY_WITHIN = 60.0
USER = "tracekb"


def bindir() -> Path:
    """The directory of Debian's PostgreSQL server binaries (the newest version installed)."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(p.split("/")[4]))
    if not found:
        raise RuntimeError("PostgreSQL's server binaries are missing (/usr/lib/postgresql/*/bin); "
                           "`make test` installs the postgresql package")
    return Path(found[-1]).parent


class PostgresServer:
    """One throw-away cluster; `stop` and `start` again keep its data (a server restart).

    `standby_of`, a running server, makes this one its hot standby instead of a new cluster:
    a base backup of it (`pg_basebackup`) that streams its WAL from it, read-only."""

    def __init__(self, standby_of: PostgresServer | None = None) -> None:
        self.bin = bindir()
        self.password = standby_of.password if standby_of is not None else secrets.token_urlsafe(16)
        self.port = free_port()
        self.root = Path(tempfile.mkdtemp(prefix="tracekb-pg-"))
        self.data = self.root / "cluster"
        self.log = self.root / "server.log"
        self.process: subprocess.Popen[bytes] | None = None
        self._as: list[str] = []
        if os.geteuid() == 0:
            account = pwd.getpwnam("postgres")
            os.chown(self.root, account.pw_uid, account.pw_gid)
            self._as = ["setpriv", f"--reuid={account.pw_uid}", f"--regid={account.pw_gid}", "--init-groups"]
        self._databases = 0
        if standby_of is not None:
            self._base_backup(standby_of)
            return
        pwfile = self.root / "pwfile"
        pwfile.write_text(self.password + "\n")
        if self._as:
            os.chown(pwfile, account.pw_uid, account.pw_gid)
        subprocess.run([*self._as, str(self.bin / "initdb"), "-D", str(self.data), "-U", USER,
                        "--auth=scram-sha-256", f"--pwfile={pwfile}", "--no-sync", "-E", "UTF8"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=self.root)
        pwfile.unlink()

    def _base_backup(self, primary: PostgresServer) -> None:
        """The cluster as a base backup of `primary`, set up to stream from it (PostgreSQL's own
        replication: initdb allows replication connections from 127.0.0.1 by password)."""
        # --checkpoint=fast: a spread checkpoint, the default, makes the backup wait up to
        # checkpoint_timeout × checkpoint_completion_target (4.5 min) on an idle server.
        subprocess.run([*self._as, str(self.bin / "pg_basebackup"), "-h", "127.0.0.1", "-p", str(primary.port),
                        "-U", USER, "-D", str(self.data), "-X", "stream", "-R", "--no-sync", "--checkpoint=fast"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=self.root,
                       env={**os.environ, "PGPASSWORD": self.password})
        with (self.data / "postgresql.auto.conf").open("a") as conf:  # the last setting of a name counts
            conf.write(f"primary_conninfo = 'host=127.0.0.1 port={primary.port} user={USER} "
                       f"password={self.password}'\n")

    def url(self, database: str = "postgres") -> str:
        return f"postgresql://{USER}:{self.password}@127.0.0.1:{self.port}/{database}"

    def start(self) -> PostgresServer:
        with self.log.open("ab") as log:
            self.process = subprocess.Popen(
                [*self._as, str(self.bin / "postgres"), "-D", str(self.data), "-p", str(self.port),
                 "-c", "listen_addresses=127.0.0.1", "-c", f"unix_socket_directories={self.root}",
                 "-c", "fsync=on", "-c", "synchronous_commit=on"],
                stdout=log, stderr=log, cwd=self.root)  # the postgres user may not read the checkout
        deadline = time.monotonic() + READY_WITHIN
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"postgres exited {self.process.returncode}: {self.log.read_text()[-2000:]}")
            try:
                psycopg.connect(self.url(), connect_timeout=2).close()
                return self
            except psycopg.OperationalError:
                time.sleep(0.1)
        raise RuntimeError(f"postgres did not accept connections in {READY_WITHIN:.0f} s")

    def stop(self, mode: signal.Signals = signal.SIGINT) -> None:
        """A fast shutdown (SIGINT): sessions are ended, committed data stays.  SIGQUIT, an
        immediate shutdown, skips the shutdown checkpoint (WAL replay would redo it)."""
        if self.process is None:
            return
        self.process.send_signal(mode)
        try:
            self.process.wait(timeout=READY_WITHIN)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.process = None

    def new_database(self) -> str:
        """The URL of a new, empty database."""
        self._databases += 1
        name = f"journal_{self._databases}"
        with psycopg.connect(self.url(), autocommit=True) as conn:
            conn.execute(f"CREATE DATABASE {name}")
        return self.url(name)

    def remove(self) -> None:
        # Immediate: the cluster is deleted, and a session's server that made tens of databases
        # would spend tens of seconds writing them out at a fast shutdown.
        self.stop(signal.SIGQUIT)
        shutil.rmtree(self.root, ignore_errors=True)
