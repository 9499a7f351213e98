"""Prometheus metrics of the service (GET /metrics).

Under `tracekb serve --workers N` the parent sets PROMETHEUS_MULTIPROC_DIR for every worker:
prometheus_client then keeps each process's values in files there, and GET /metrics on any
worker sums them over all the workers (the engine queue over the live ones, the journal
entries as the highest), so a scrape sees the whole service wherever its connection lands.
"""

from __future__ import annotations

import logging
import os
import time

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from prometheus_client.multiprocess import MultiProcessCollector
from starlette.types import ASGIApp, Message, Receive, Scope, Send

log = logging.getLogger("tracekb.service")

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"


class Metrics:
    """One registry per app, so several apps in one process do not collide."""

    def __init__(self, replica: bool = False) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter("tracekb_requests_total", "HTTP requests by endpoint and status.",
                                ["endpoint", "status"], registry=self.registry)
        self.latency = Histogram("tracekb_request_seconds", "HTTP request latency by endpoint.", ["endpoint"],
                                 buckets=(0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5),
                                 registry=self.registry)
        self.engine_queue = Gauge("tracekb_engine_queue_depth", "Engine calls waiting or running.",
                                  registry=self.registry, multiprocess_mode="livesum")
        self.auth_failures = Counter("tracekb_auth_failures_total",
                                     "Failed authentications (401), each journaled or counted in a summary.",
                                     registry=self.registry)
        self.journal_entries = Gauge("tracekb_journal_entries", "Transactions in the journal (a replica: "
                                     "those it has applied).", registry=self.registry, multiprocess_mode="max")
        self.replayed_at_start = Gauge("tracekb_replayed_at_start", "Journal entries the start replayed after the "
                                       "snapshot it loaded (--workers: one a process, by pid).",
                                       registry=self.registry, multiprocess_mode="liveall")
        if replica:  # tracekb serve --replica-of: read from the journal at each scrape
            self.replica_lag_entries = Gauge("tracekb_replica_lag_entries", "Journal entries committed on the "
                                             "primary and not yet applied here.", registry=self.registry)
            self.replica_lag_seconds = Gauge("tracekb_replica_lag_seconds", "Seconds since the oldest entry not "
                                             "yet applied here was committed (0 when none).", registry=self.registry)
            self.replica_following = Gauge("tracekb_replica_following", "1 while following, 0 once the journal "
                                           "did not verify.", registry=self.registry)
            self.replica_readable = Gauge("tracekb_replica_journal_readable", "1 when the primary's journal could "
                                          "be read at this scrape.", registry=self.registry)

        # The labelled children of each endpoint and status (a few dozen): `labels` looks them
        # up under a lock and builds the key each time, a third of the cost of counting a request.
        self._children: dict[tuple[str, int], tuple[Counter, Histogram]] = {}

    def observe(self, endpoint: str, status: int, seconds: float) -> None:
        children = self._children.get((endpoint, status))
        if children is None:
            children = self._children[endpoint, status] = (self.requests.labels(endpoint, str(status)),
                                                           self.latency.labels(endpoint))
        children[0].inc()
        children[1].observe(seconds)

    def request_done(self, endpoint: str, scope: Scope, status: int, seconds: float) -> None:
        """Counts a request and logs it (never the query text): at INFO when it was refused or
        failed, else at DEBUG (a log line each would cost a sixth of an ask's time, bench.http)."""
        self.observe(endpoint, status, seconds)
        log.log(logging.DEBUG if status < 400 else logging.INFO, "%s %s %d %.1fms",
                scope["method"], scope["path"], status, seconds * 1000)

    def render(self) -> bytes:
        """This process's metrics, or every worker's together (see the module docstring)."""
        folder = os.environ.get("PROMETHEUS_MULTIPROC_DIR")
        if not folder:
            return generate_latest(self.registry)
        registry = CollectorRegistry()
        MultiProcessCollector(registry, path=folder)
        return generate_latest(registry)


class RequestLog:
    """ASGI middleware: the metrics of every request, and a log line (never the query text);
    at INFO for refused or failed requests, at DEBUG for the others."""

    def __init__(self, app: ASGIApp, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500

        async def tracking_send(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        finally:
            route = scope.get("route")
            self.metrics.request_done(getattr(route, "path", "other"), scope, status, time.perf_counter() - start)
