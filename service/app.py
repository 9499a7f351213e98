"""The FastAPI application: TELL/ASK over HTTP with bearer tokens and roles.

Engine calls other than asks never run on the event loop: each is handed to a
small pool of engine threads (the bridge serialises them and lets concurrent
tells share one journal commit); a short ask may be answered on the loop itself
(`service/asker.py`).  `POST /ask` is served ahead of FastAPI's routing and
dependency machinery (`FastRoute`).  Errors always come back as
`{"error": {"type", "message"}}`.
Replies are the engine's dicts as they are: the response models document the
contract in the OpenAPI schema, and the engine already produces that shape.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import TYPE_CHECKING, Any, TypeVar

import orjson
from fastapi import Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.routing import APIRoute
from pydantic import BaseModel, ValidationError
from starlette.convertors import Convertor, register_url_convertor
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.requests import ClientDisconnect
from starlette.types import ASGIApp, Receive, Scope, Send

from tracekb.kb import Ask, KnowledgeBase, QueryError
from tracekb.kb.neem import validations
from tracekb.kb.trail.journal import rfc3339

from . import neems, signing
from .asker import Asker
from .auth import (
    READERS,
    WRITERS,
    FromEnvironment,
    NameTaken,
    NoSuchToken,
    NotChangeable,
    Principal,
    Refused,
    TokenStore,
)
from .auth_failures import AuthFailures
from .limits import BodySizeLimit, too_large
from .metrics import CONTENT_TYPE, Metrics, RequestLog
from .models import (
    AskReply,
    AskRequest,
    ErrorReply,
    Health,
    RevokeRequest,
    RotateRequest,
    TellReply,
    TellRequest,
    TokenList,
    TokenReply,
    TokenRequest,
    TokenRevoked,
    error_responses,
    request_body,
)
from .replica import ReadOnly, Replica
from .signers import SignerStore

if TYPE_CHECKING:
    from .worker_roles import Reader

log = logging.getLogger("tracekb.service")
T = TypeVar("T")
B = TypeVar("B", bound=BaseModel)

#: How long an ask may run on the event loop before it is handed to the ask thread.
INLINE_ASK_SECONDS = 0.005

ERRORS = error_responses({400: "The query or body was refused.", 408: "The query's time limit was hit.",
                          503: "The journal could not commit (e.g. the disk is full); nothing changed."})


class TokenName(Convertor[str]):
    """A token name in a path: any text, `/` too (names may hold one), except that it does not end
    in `/rotate`, so that `DELETE /tokens/{name}` does not also claim `/tokens/{name}/rotate`."""

    regex = r"(?:(?!/rotate$)[\s\S])+"

    def convert(self, value: str) -> str:
        return value

    def to_string(self, value: str) -> str:
        return value


register_url_convertor("token_name", TokenName())


class APIError(Exception):
    """An error reply: HTTP status, error type and message."""

    def __init__(self, status: int, type: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.type = type
        self.message = message


def error_response(status: int, type: str, message: str, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse({"error": {"type": type, "message": message}}, status_code=status, headers=headers)


class JSONBytes(Response):
    """A JSON reply written by orjson, a tenth of `json.dumps`'s time for an answer; an integer
    beyond 64 bits, which orjson refuses, is written by `json.dumps` as `JSONResponse` does.
    `bytes` are JSON text already (an answer written by the bridge) and are sent as they are."""

    media_type = "application/json"

    def render(self, content: Any) -> bytes:
        if isinstance(content, bytes):
            return content
        try:
            return orjson.dumps(content)
        except TypeError:
            return json.dumps(content, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode()


class FastRoute:
    """An ASGI app: `method path` is served by `handler`, a plain ASGI app, ahead of FastAPI
    (its telemetry check, middleware stack, routing and dependency machinery: together several
    times an ask's own time, bench.http); every other request, and the lifespan, goes to `app`."""

    def __init__(self, app: ASGIApp, method: str, path: str, handler: ASGIApp) -> None:
        self.app = app
        self.method = method
        self.path = path
        self.handler = handler

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["path"] == self.path and scope["method"] == self.method:
            await self.handler(scope, receive, send)
        else:
            await self.app(scope, receive, send)


async def read_body(receive: Receive, max_bytes: int) -> bytes | None:
    """A request's body, as `Request.body` reads it but without its async generator; None
    when it grows over `max_bytes`."""
    chunks = []
    received = 0
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            raise ClientDisconnect
        chunk = message.get("body", b"")
        received += len(chunk)
        if received > max_bytes:
            return None
        chunks.append(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks)


def plain_query(raw: bytes) -> str | None:
    """The query of an ask's body that holds a non-empty `query` string and nothing else, the
    common ask, read by orjson; None for any other body, which `AskRequest` validates and
    refuses with its errors.  Validating the model took 10-15 µs of a cold ask, a quarter of
    what the service added to it over HTTP (bench/RESULTS.md, session 10)."""
    try:
        body = orjson.loads(raw)
    except orjson.JSONDecodeError:
        return None
    if type(body) is dict and len(body) == 1:
        query = body.get("query")
        if type(query) is str and query:
            return query
    return None


def source_of(scope: Scope) -> str:
    """The client address of a request, as journaled for failed authentications."""
    client = scope.get("client")
    return client[0] if client else "unknown"


def request_line(scope: Scope) -> str:
    """`METHOD /path` of a request."""
    return f"{scope['method']} {scope['path']}"


def allowed_methods(app: FastAPI, path: str) -> list[str]:
    """The methods of the routes serving `path`: those of its literal route if it has one."""
    routes = [r for r in app.routes if isinstance(r, APIRoute) and r.path_regex.match(path)]
    literal = [r for r in routes if r.path == path]
    return sorted({m for r in literal or routes for m in r.methods})


def create_app(kb: KnowledgeBase, tokens: TokenStore, *, max_body_bytes: int = 1 << 20, engine_threads: int = 4,
               auth_failure_window: float = 60.0, auth_failure_sources: int = 16,
               usage_interval: float = 60.0, signers: SignerStore | None = None,
               replica: Replica | None = None, reader: Reader | None = None) -> FastRoute:
    """The service for `kb`, authenticating against `tokens`; signatures re-authenticate
    against `signers` (in memory when not given; `service.signing`).  Failed authentications are
    journaled per `auth_failure_window` seconds and source address (`service.auth_failures`);
    when tokens were last used is written every `usage_interval` seconds and at shutdown.

    With `replica` (`service.replica`) the service is a read replica: it follows the journal of
    the read-only `kb`, refuses every change naming the primary, and reports its lag; what it
    would journal (failed authentications, refused roles) goes to the log instead.
    With `reader`, `kb` is a read-only follower too, a reader of `tracekb serve --workers`
    (`service.worker_roles`): it catches up before each ask, and journals and writes token uses
    through the writer, which every change is relayed to before it reaches this app."""
    engine = ThreadPoolExecutor(max_workers=engine_threads, thread_name_prefix="tracekb-engine")
    # Asks have one thread of their own (service/asker.py): the bridge runs one Prolog call at a
    # time anyway, and several threads taking turns at its lock and the GIL cost more than they
    # overlap (bench.http).  When the service is not busy, a short ask is answered on the event
    # loop instead: the hand-off to the thread costs more than the ask.
    # Answers come as JSON text made by the bridge, without building Python values or taking
    # the GIL once an answer on the ask thread (kb/engine/_swipl.c).
    metrics = Metrics(replica=replica is not None)
    # An ask counts in the engine queue gauge only once handed to the ask thread: one answered
    # inline holds the loop, so no scrape could see it counted.
    asker = Asker(kb, inline_limit=min(INLINE_ASK_SECONDS, kb.time_limit), as_json=True,
                  queue_depth=metrics.engine_queue)
    metrics.replayed_at_start.set(kb.replayed_at_start)

    async def queued(call: Awaitable[T]) -> T:
        """Awaits an engine call, counted in the engine queue depth meanwhile."""
        metrics.engine_queue.inc()
        try:
            return await call
        finally:
            metrics.engine_queue.dec()

    async def run(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """Runs an engine call on the engine threads (tells share their group commits there)."""
        loop = asyncio.get_running_loop()
        return await queued(loop.run_in_executor(engine, partial(fn, *args, **kwargs)))

    async def journal_event(op: str, actor: str, detail: str, role: str) -> None:
        """Journals a fact-less event; a replica's journal is its primary's, so a replica logs it;
        a worker's reader journals it through the writer."""
        if replica is not None:
            log.warning("%s by %s (role %s): %s; logged, not journaled (a replica writes no journal)",
                        op, actor, role, detail)
            return
        if reader is not None:
            await reader.record(op, actor, detail, None, role)
            return
        await run(kb.record, op, actor, detail, role=role)

    async def journal_anonymous(op: str, detail: str) -> None:
        await journal_event(op, "anonymous", detail, "anonymous")

    failures = AuthFailures(journal_anonymous, window=auth_failure_window, max_sources=auth_failure_sources,
                            on_failure=metrics.auth_failures.inc)

    signatures = signing.Signing(kb, signers if signers is not None else SignerStore(), run,
                                 window=auth_failure_window)

    async def identify(header: str, scope: Scope) -> Principal:
        """The principal of an `Authorization` header; 401 (APIError) for a missing, unknown or
        refused token, journaled as a failure from the request's client."""
        scheme, _, token = header.partition(" ")
        token = token.strip()
        try:
            found = tokens.authenticate(token) if token and scheme.lower() == "bearer" else None
        except Refused as exc:  # the same bounded path as unknown tokens, naming the token for detection
            await failures.failed(source_of(scope), request_line(scope), f"{exc.type} {exc.name!r}")
            raise APIError(401, exc.type, exc.message) from None
        if found is None:
            await failures.failed(source_of(scope), request_line(scope))
            raise APIError(401, "authentication_error", "missing or unknown bearer token")
        return found

    async def authorize_scope(header: str, scope: Scope, roles: tuple[str, ...]) -> Principal:
        """`identify`, then 403 (APIError) for a role not in `roles`, journaled."""
        who = await identify(header, scope)
        if who.role not in roles:
            what = request_line(scope)
            await journal_event("permission_denied", who.name, what, who.role)
            raise APIError(403, "permission_error", f"role {who.role!r} may not {what}")
        return who

    async def authorize(request: Request, roles: tuple[str, ...]) -> Principal:
        return await authorize_scope(request.headers.get("authorization", ""), request.scope, roles)

    def allowed(*roles: str) -> Callable[[Request], Awaitable[Principal]]:
        async def check(request: Request) -> Principal:
            return await authorize(request, roles)

        return check

    async def body_of(request: Request, model: type[B]) -> B:
        try:
            return model.model_validate_json(await request.body())
        except ValidationError as exc:
            raise RequestValidationError(exc.errors()) from None

    app = FastAPI(
        title="TraceKB",
        version="0.1.0",
        description="Knowledge service for traceable robotic sterility testing: TELL, UNTELL and three-valued ASK.",
        openapi_url=None,
        docs_url=None,
        redoc_url=None,
    )
    if replica is not None:  # innermost: refusals are counted and size-limited as every request is
        app.add_middleware(ReadOnly, tokens=tokens, message=replica.refusal())
    app.add_middleware(BodySizeLimit, max_bytes=max_body_bytes)
    app.add_middleware(RequestLog, metrics=metrics)

    @app.exception_handler(APIError)
    async def api_error(_: Request, exc: APIError) -> JSONResponse:
        headers = {"WWW-Authenticate": "Bearer"} if exc.status == 401 else None
        return error_response(exc.status, exc.type, exc.message, headers)

    @app.exception_handler(QueryError)
    async def query_error(_: Request, exc: QueryError) -> JSONResponse:
        # system_error: the store could not commit (e.g. the disk is full); the request changed nothing.
        status = {"time_limit_exceeded": 408, "system_error": 503}.get(exc.type, 400)
        return error_response(status, exc.type, exc.message)

    @app.exception_handler(RequestValidationError)
    async def invalid_body(_: Request, exc: RequestValidationError) -> JSONResponse:
        problems = exc.errors()
        first = problems[0] if problems else {}
        kind = {"json_invalid": "syntax_error", "missing": "instantiation_error"}.get(first.get("type", ""), "type_error")
        where = ".".join(str(p) for p in first.get("loc", ()) if p != "body")
        return error_response(400, kind, f"{where or 'body'}: {first.get('msg', 'invalid request body')}")

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        kind = {404: "existence_error", 405: "method_not_allowed"}.get(exc.status_code, "http_error")
        headers = exc.headers
        if exc.status_code == 405:  # Starlette names only the first route of the path (GET and POST /neems are two)
            headers = {"Allow": ", ".join(allowed_methods(app, request.url.path))}
        return error_response(exc.status_code, kind, str(exc.detail), headers)

    @app.exception_handler(Exception)
    async def unexpected(_: Request, exc: Exception) -> JSONResponse:
        log.exception("unexpected error")
        return error_response(500, "system_error", "internal error; the request changed nothing")

    @app.get("/health", response_model=Health, response_model_exclude_none=True,
             responses={503: {"model": ErrorReply, "description": "The journal cannot commit (system_error): "
                                                                  "writes are refused until it can; a replica: "
                                                                  "its primary's journal cannot be read "
                                                                  "(system_error) or does not verify "
                                                                  "(integrity_error)."}})
    async def health() -> Any:
        if replica is not None:
            return await replica_health()
        problem = await run(kb.journal_problem)
        if problem is not None:
            return error_response(503, "system_error", problem)
        return {"status": "ok", "gmp": kb.gmp}  # traced clients refuse unknown classes under --gmp

    async def replica_health() -> Any:
        assert replica is not None
        failure = kb.follow_failure
        if failure is not None:
            return error_response(503, "integrity_error", f"following stopped at entry {kb.tx}: {failure}")
        try:
            lag = await run(kb.lag)
        except QueryError as exc:
            return error_response(503, "system_error", f"this replica cannot read the journal in {replica.name}: "
                                                       f"{exc.message}")
        return {"status": "ok", "gmp": kb.gmp, "replica_of": replica.name, "position": lag.position,
                "lag_entries": lag.entries, "lag_seconds": round(lag.seconds, 3), "listening": replica.listening,
                "replayed_at_start": kb.replayed_at_start}

    # TELL, UNTELL and ASK authorize the caller, then read their body: resolving FastAPI
    # dependencies and body parameters took a third of the time an ask spent in the app
    # (bench.http, py-spy).  The other endpoints use `allowed` dependencies, which FastAPI also
    # runs first.

    def refuse_reserved(query: str) -> None:
        why = validations.reserved(query)
        if why is not None:
            raise APIError(403, "permission_error", why)

    @app.post("/tell", response_model=TellReply, responses=ERRORS, openapi_extra=request_body(TellRequest))
    async def tell(request: Request) -> JSONResponse:
        who = await authorize(request, WRITERS)
        body = await body_of(request, TellRequest)
        refuse_reserved(body.query)
        return JSONResponse(await run(kb.tell, body.query, reason=body.reason, actor=who.name, role=who.role))

    @app.post("/untell", response_model=TellReply, responses=ERRORS, openapi_extra=request_body(TellRequest))
    async def untell(request: Request) -> JSONResponse:
        who = await authorize(request, WRITERS)
        body = await body_of(request, TellRequest)
        refuse_reserved(body.query)
        return JSONResponse(await run(kb.untell, body.query, reason=body.reason, actor=who.name, role=who.role))

    # POST /ask is served by `serve_ask` ahead of FastAPI (FastRoute, at the end); the route
    # declares it for the OpenAPI schema and answers the same way.

    @app.post("/ask", response_model=AskReply, response_model_exclude_none=True, responses=ERRORS,
              openapi_extra=request_body(AskRequest))
    async def ask(request: Request) -> Response:
        try:
            await authorize(request, READERS)
        except APIError as exc:
            return await api_error(request, exc)
        return await answer(request, await request.body())

    async def answer(request: Request, raw: bytes) -> Response:
        """The reply to an authorized ask of body `raw`: 400 for a refused body, else the
        answer or its error."""
        query = plain_query(raw)
        if query is None:
            try:
                body: AskRequest | None = AskRequest.model_validate_json(raw)
            except ValidationError as exc:
                return await invalid_body(request, RequestValidationError(exc.errors()))
            min_tx = body.min_tx
        else:
            body, min_tx = None, None
        if reader is not None:
            try:
                await reader.caught_up()  # read-your-writes: what the writer acknowledged so far
            except QueryError as exc:
                return await query_error(request, exc)
        time_limit = None
        if min_tx is not None and min_tx > kb.tx:
            waited = time.monotonic()
            behind = await read_your_writes(min_tx)
            if behind is not None:
                return behind
            time_limit = max(kb.time_limit - (time.monotonic() - waited), 0.001)  # the wait is part of the ask's
        try:
            if body is None:
                ask = Ask(query)
            else:
                ask = Ask(body.query, body.limit, body.as_of, body.explain, time_limit, bindings=body.binding_values())
            return JSONBytes(await asker.ask(ask))
        except QueryError as exc:
            return await query_error(request, exc)
        except Exception as exc:
            return await unexpected(request, exc)

    async def read_your_writes(min_tx: int) -> Response | None:
        """None once transaction `min_tx` is applied; else the error reply: a replica waits for
        it within the ask's time limit (then 503 `replica_behind`), the primary has all it has."""
        if replica is None:
            return error_response(400, "domain_error", f"transaction {min_tx} is not committed; the newest is {kb.tx}")
        if await replica.wait_for(min_tx, kb.time_limit):
            return None
        why = f"following stopped: {kb.follow_failure}" if kb.follow_failure else \
            f"not within the time limit of {kb.time_limit:g} s"
        return error_response(503, "replica_behind", f"this replica has applied the journal up to transaction "
                                                     f"{kb.tx}, not yet {min_tx} ({why}); ask again, or ask the "
                                                     f"primary")

    async def serve_ask(scope: Scope, receive: Receive, send: Send) -> None:
        """`POST /ask` as the route above answers it, with what `RequestLog` and `BodySizeLimit`
        do for every other request done here, without their wrappers: 413 for a declared
        oversized body, 401 or 403, then the body read (413 when it grows over the limit), 400
        for a refused one, then the answer; counted in the metrics as `/ask`."""
        start = time.perf_counter()
        status = 500
        try:
            authorization, declared = None, None
            for name, value in scope["headers"]:
                if name == b"authorization" and authorization is None:  # the first, as Request.headers has it
                    authorization = value
                elif name == b"content-length":  # the last, as BodySizeLimit has it
                    declared = value
            if declared is not None and declared.isdigit() and int(declared) > max_body_bytes:
                status, headers, body = too_large(max_body_bytes)
            else:
                request = Request(scope, receive)
                try:
                    await authorize_scope((authorization or b"").decode("latin-1"), scope, READERS)
                except APIError as exc:
                    response = await api_error(request, exc)
                else:
                    raw = await read_body(receive, max_body_bytes)
                    response = None if raw is None else await answer(request, raw)
                if response is None:
                    status, headers, body = too_large(max_body_bytes)
                else:
                    status, headers, body = response.status_code, response.raw_headers, response.body
            await send({"type": "http.response.start", "status": status, "headers": headers})
            await send({"type": "http.response.body", "body": body})
        except ClientDisconnect:
            return
        finally:
            metrics.request_done("/ask", scope, status, time.perf_counter() - start)

    # Tokens (issue 18: listing, expiry, revocation, rotation).  Each change is journaled with
    # who (the admin's token name) and why (the request's reason), after the token file is
    # written: a change that could not be stored is neither in effect nor journaled.

    token_errors = error_responses({403: "The TRACEKB_ADMIN_TOKEN admin cannot be changed over HTTP.",
                                    404: "No token has this name.",
                                    409: "The token is revoked already."})

    def token_change_error(exc: Exception) -> APIError:
        if isinstance(exc, NoSuchToken):
            return APIError(404, "existence_error", str(exc))
        if isinstance(exc, FromEnvironment):
            return APIError(403, "permission_error", str(exc))
        return APIError(409, "conflict_error", str(exc))

    def expiry_note(expires: float | None) -> str:
        return "" if expires is None else f", expires {rfc3339(expires)}"

    @app.get("/tokens", response_model=TokenList)
    async def list_tokens(who: Principal = Depends(allowed("admin"))) -> dict[str, Any]:
        return {"tokens": tokens.listing()}

    @app.post("/tokens", response_model=TokenReply,
              responses={**ERRORS, **error_responses({409: "A token with this name exists already."})})
    async def create_token(body: TokenRequest, who: Principal = Depends(allowed("admin"))) -> dict[str, Any]:
        try:
            token, expires = tokens.create(body.name, body.role, body.expires_in)
        except NameTaken as exc:
            raise APIError(409, "conflict_error", str(exc)) from None
        await run(kb.record, "token_created", who.name,
                  f"token for {body.name!r} with role {body.role}{expiry_note(expires)}", reason=body.reason,
                  role=who.role)
        return {"token": token, "name": body.name, "role": body.role, "expires": expires and rfc3339(expires)}

    @app.delete("/tokens/{name:token_name}", response_model=TokenRevoked, responses={**ERRORS, **token_errors},
                openapi_extra=request_body(RevokeRequest))
    async def revoke_token(name: str, request: Request, who: Principal = Depends(allowed("admin"))) -> dict[str, Any]:
        body = await body_of(request, RevokeRequest)
        try:
            when = tokens.revoke(name)
        except (NoSuchToken, NotChangeable) as exc:
            raise token_change_error(exc) from None
        await run(kb.record, "token_revoked", who.name, f"token {name!r}", reason=body.reason, role=who.role)
        return {"name": name, "revoked": rfc3339(when)}

    @app.post("/tokens/{name:token_name}/rotate", response_model=TokenReply, responses={**ERRORS, **token_errors},
              openapi_extra=request_body(RotateRequest))
    async def rotate_token(name: str, request: Request, who: Principal = Depends(allowed("admin"))) -> dict[str, Any]:
        raw = await request.body()
        body = await body_of(request, RotateRequest) if raw.strip() else RotateRequest()
        try:
            token, role, expires = tokens.rotate(name, body.expires_in)
        except (NoSuchToken, NotChangeable) as exc:
            raise token_change_error(exc) from None
        await run(kb.record, "token_rotated", who.name, f"token {name!r}{expiry_note(expires)}", reason=body.reason,
                  role=who.role)
        return {"token": token, "name": name, "role": role, "expires": expires and rfc3339(expires)}

    @app.get("/metrics", response_class=Response, responses={200: {"content": {CONTENT_TYPE: {}}}})
    async def prometheus(who: Principal = Depends(allowed(*READERS))) -> Response:
        metrics.journal_entries.set(kb.tx)
        if replica is not None:
            await replica_metrics()
        return Response(metrics.render(), media_type=CONTENT_TYPE)

    async def replica_metrics() -> None:
        """The lag gauges, read from the journal now (kept as they were when it cannot be read)."""
        try:
            lag = await run(kb.lag)
        except QueryError:
            metrics.replica_readable.set(0)
            return
        metrics.replica_readable.set(1)
        metrics.replica_lag_entries.set(lag.entries)
        metrics.replica_lag_seconds.set(lag.seconds)
        metrics.replica_following.set(0 if kb.follow_failure else 1)

    app.include_router(neems.router(kb, run, writer=allowed(*WRITERS), reader=allowed(*READERS)))
    app.include_router(signing.router(kb, signatures, admin=allowed("admin"), signer_role=allowed("auditor", "admin"),
                                      reader=allowed(*READERS), body_of=body_of))

    @app.get("/openapi.json", include_in_schema=False)
    async def openapi(who: Principal = Depends(allowed(*READERS))) -> dict[str, Any]:
        return app.openapi()

    async def close_windows() -> None:
        """Journals each window's failure counts when it ends, even if no failure follows."""
        while True:
            left = failures.seconds_left()
            await asyncio.sleep(min(1.0, failures.window) if left is None else left + 0.01)
            try:
                await failures.flush_due()
            except Exception:
                pass  # logged by AuthFailures; the next window tries again

    async def flush_usage() -> None:
        """Writes when tokens were last used (a reader hands them to the writer instead)."""
        if reader is None:
            await run(tokens.flush_usage)
            return
        used = tokens.take_usage()
        try:
            await reader.send_usage(used)
        except Exception:
            tokens.note_usage(used)  # sent again with the next flush
            raise

    async def write_usage() -> None:
        """Writes when tokens were last used, every `usage_interval` seconds: not per request,
        which would be an fsync per request."""
        while True:
            await asyncio.sleep(usage_interval)
            try:
                await flush_usage()
            except Exception as exc:
                log.error("cannot write when tokens were last used: %s", exc)  # the next flush tries again

    flusher: list[asyncio.Task[None]] = []

    @app.on_event("startup")
    async def start_flusher() -> None:
        flusher.append(asyncio.create_task(close_windows()))
        if replica is None:  # a replica writes no file: its tokens.json is a copy of the primary's
            flusher.append(asyncio.create_task(write_usage()))
        if reader is not None:
            flusher.append(asyncio.create_task(reader.follow()))
        signatures.start()
        if replica is not None:
            replica.start(asyncio.get_running_loop(), tokens)

    @app.on_event("shutdown")
    async def stop_engine() -> None:
        for task in flusher:
            task.cancel()
        await signatures.close()  # before the engine stops: no count is lost at a clean shutdown
        await failures.close()
        try:
            if replica is None:
                await flush_usage()
        except Exception as exc:
            log.error("cannot write when tokens were last used: %s", exc)
        if replica is not None:
            replica.stop()
        asker.close()
        engine.shutdown(wait=True)

    return FastRoute(app, "POST", "/ask", serve_ask)
