"""NEEM endpoints: episodes, sensor evidence, exports, import, review signatures, the report.

| method and path               | roles                      | does                                  |
|-------------------------------|----------------------------|---------------------------------------|
| `POST /neems`                 | controller, admin          | creates an episode → `{"id", "iri", "tx"}` |
| `POST /neems/{id}/end`        | controller, admin          | ends it and signs a checkpoint        |
| `GET /neems`                  | controller, auditor, admin | lists episodes with time, status, counts |
| `GET /neems/{id}`             | controller, auditor, admin | the action tree and its signatures    |
| `POST /blobs`                 | controller, admin          | stores evidence (raw body) → `{"sha256", ...}` |
| `GET /blobs/{sha256}`         | controller, auditor, admin | the evidence bytes                    |
| `GET /neems/{id}/export`      | controller, auditor, admin | `?format=turtle|jsonld|owl|prov-json|knowrob` |
| `POST /neems/import`          | controller, admin          | tells a KnowRob export (raw tar body) |
| `POST /neems/{id}/sign`       | auditor, admin             | a review signature (`service.signing`) |
| `GET /neems/{id}/report`      | controller, auditor, admin | the audit report (HTML); `?explain=all` |

`{id}` is the local name of the episode's IRI (`Episode_3f2a…`). Reads take `as_of` (Unix
seconds or RFC 3339 with the offset) to answer as the knowledge base knew it then. Every engine call runs on
the service's engine threads.
"""

from __future__ import annotations

import shutil
import tempfile
import weakref
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any, Literal, TypeVar

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response

from tracekb.kb import KnowledgeBase, QueryError
from tracekb.kb.errors import NotFound
from tracekb.kb.neem import blobs, episodes, exports, report, signatures

from .auth import Principal
from .models import (
    BlobStored,
    Neem,
    NeemCreate,
    NeemCreated,
    NeemEnd,
    NeemEnded,
    NeemImported,
    NeemList,
    error_responses,
)

T = TypeVar("T")
Runner = Callable[..., Awaitable[Any]]
Check = Callable[[Request], Awaitable[Principal]]

ERRORS = error_responses({400: "Bad id, parameter or body.", 404: "No such episode or blob."})
AS_OF = Query(default=None, description="Answer as the knowledge base knew it then: Unix seconds or an RFC 3339 time with its UTC offset.")


def blob_store(kb: KnowledgeBase) -> blobs.BlobStore:
    """`<data>/blobs`, or a private temporary directory for a store in memory."""
    root = kb.data_dir / "blobs" if kb.data_dir is not None else Path(tempfile.mkdtemp(prefix="tracekb-blobs-"))
    return blobs.BlobStore(root)


def router(kb: KnowledgeBase, run: Runner, *, writer: Check, reader: Check) -> APIRouter:
    """The NEEM routes over `kb`; `run` hands a call to the engine threads; the checks authorise.
    The signature routes are `service.signing`'s."""
    api = APIRouter(tags=["neems"], responses=ERRORS)
    store = blob_store(kb)
    if kb.data_dir is None:  # a store in memory: its blobs end with the service, as its facts do,
        # and at the latest with the process, for an app whose lifespan never ran (bench.ask_cold left 12)
        remove = weakref.finalize(store, shutil.rmtree, store.root, ignore_errors=True)
        api.add_event_handler("shutdown", remove)

    async def engine(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """`run`, with a missing episode or blob as 404 (`existence_error`) rather than 400."""
        try:
            return await run(fn, *args, **kwargs)
        except NotFound as exc:
            raise HTTPException(404, exc.message) from None

    @api.post("/neems", status_code=201, response_model=NeemCreated)
    async def create(body: NeemCreate, who: Principal = Depends(writer)) -> JSONResponse:
        made = await engine(episodes.create, kb, body.name, who.name, body.begin, role=who.role)
        return JSONResponse(made, status_code=201)

    @api.post("/neems/import", status_code=201, response_model=NeemImported,
              openapi_extra={"requestBody": {"required": True,
                                             "description": "A KnowRob export (tar), as GET /neems/{id}/export?format=knowrob gives it.",
                                             "content": {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}}})
    async def import_neem(request: Request, who: Principal = Depends(writer)) -> JSONResponse:
        content = await request.body()
        if not content:
            raise QueryError("domain_error", "empty body: send a KnowRob export (tar) as the request body")
        return JSONResponse(await engine(exports.import_knowrob, kb, content, who.name, who.role), status_code=201)

    @api.post("/neems/{id}/end", response_model=NeemEnded)
    async def end(id: str, body: NeemEnd, who: Principal = Depends(writer)) -> JSONResponse:
        def end_it() -> dict[str, Any]:
            return episodes.end(kb, episodes.resolve(kb, id), who.name, body.end, body.exception, role=who.role)

        return JSONResponse(await engine(end_it))

    @api.get("/neems", response_model=NeemList)
    async def list_neems(as_of: str | None = AS_OF, who: Principal = Depends(reader)) -> JSONResponse:
        return JSONResponse({"neems": await engine(episodes.list_episodes, kb, as_of)})

    @api.get("/neems/{id}", response_model=Neem)
    async def get_neem(id: str, as_of: str | None = AS_OF, who: Principal = Depends(reader)) -> JSONResponse:
        def read() -> dict[str, Any]:
            iri = episodes.resolve(kb, id, as_of)
            # Part 11 §11.50: the signatures' manifestation wherever the signed record is shown
            return {**episodes.tree(episodes.facts(kb, iri, as_of)), "signatures": signatures.manifestations(kb, iri, as_of)}

        return JSONResponse(await engine(read))

    @api.post("/blobs", status_code=201, response_model=BlobStored,
              openapi_extra={"requestBody": {"required": True, "content": {"*/*": {"schema": {"type": "string", "format": "binary"}}}}})
    async def put_blob(request: Request, who: Principal = Depends(writer)) -> JSONResponse:
        data = await request.body()
        if not data:
            raise QueryError("domain_error", "empty blob: send the evidence bytes as the request body")
        media_type = request.headers.get("content-type", blobs.DEFAULT_MEDIA_TYPE).split(";")[0].strip()

        def put() -> str:
            name, new = store.put(data, media_type or blobs.DEFAULT_MEDIA_TYPE)
            if new:  # who stored which evidence, and when, is part of the audit trail
                kb.record("blob_stored", who.name, f"{blobs.reference(name)} {len(data)} bytes {media_type}",
                          role=who.role)
            return name

        name = await engine(put)
        return JSONResponse({"sha256": name, "size": len(data), "media_type": store.media_type(name),
                             "reference": blobs.reference(name)}, status_code=201)

    @api.get("/blobs/{sha256}", response_class=Response,
             responses={200: {"content": {"*/*": {}}, "description": "The blob's bytes, with the media type it was stored with."}})
    async def get_blob(sha256: str, who: Principal = Depends(reader)) -> Response:
        data = await engine(store.get, sha256)
        return Response(data, media_type=store.media_type(sha256), headers={"ETag": f'"{sha256}"'})

    @api.get("/neems/{id}/export", response_class=Response,
             responses={200: {"content": {t: {} for t, _ in exports.FORMATS.values()},
                              "description": "The episode in the format, carrying its audit bundle."}})
    async def export(id: str, format: str = Query(description="One of " + ", ".join(exports.FORMATS)),
                     as_of: str | None = AS_OF, who: Principal = Depends(reader)) -> Response:
        done = await engine(exports.export, kb, id, format, as_of)
        return Response(done.content, media_type=done.media_type,
                        headers={"Content-Disposition": f'attachment; filename="{done.filename}"'})

    @api.get("/neems/{id}/report", response_class=Response,
             responses={200: {"content": {"text/html": {}}, "description": "The audit report, one self-contained page."}})
    async def report_page(id: str, explain: Literal["true", "all"] = Query(
                              default="true", description='"all": every atom the feasibility rules miss, '
                                                          'not only the decisive ones.'),
                          who: Principal = Depends(reader)) -> HTMLResponse:
        return HTMLResponse(await engine(report.render, kb, id, store, "all" if explain == "all" else True))

    return api
