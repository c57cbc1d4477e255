"""Designs (recipes): upload, list, fetch, version, delete; their uniqueness.

Uploads are idempotent: the same content under the same name (the stored document's content
hash, :func:`service.jobs.kinds.designs.content_hash`) answers the design already stored with
``200`` and its id instead of storing another (``201``); a ``PUT`` equal to the latest version
answers that version with ``200``. An MES can therefore post a design on every run, and look
designs up by name or part number (``GET /v1/topologies?name=…&part_number=…``).
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from starlette.datastructures import UploadFile

from graphs.formats import ImportResult
from graphs.uniqueness import Tolerances
from schemas.bounds import MAX_NAME
from schemas.errors import InvalidTopology, LoomError
from schemas.service import TopologiesPublic, TopologyCreated, TopologyListItem, TopologyPublic
from schemas.topology import HarnessTopology
from schemas.uniqueness import TopologySummaryReport, UniquenessReport
from service.http.api.common import ERRORS, MAX_INT, UnsupportedMediaType, media_type
from service.http.deps import SessionDep, SettingsDep, TenantDep
from service.http.offload import off_loop
from service.jobs.kinds.designs import CHILD_SEGMENTS, import_design, uniqueness_json
from service.jobs.sandbox import in_child
from service.reports import UniquenessBasis, uniqueness_basis, uniqueness_report
from service.store import storage
from service.store.db import TopologyVersion

__all__ = ["router"]

router = APIRouter(prefix="/topologies", tags=["topologies"], responses=ERRORS)

_DESIGN_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": HarnessTopology.model_json_schema(by_alias=True)},
            "application/xml": {"schema": {"type": "string", "description": "KBL or VEC"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {"file": {"type": "string", "format": "binary"}},
                    "required": ["file"],
                }
            },
        },
    }
}
_RAW_TYPES = ("application/json", "application/xml", "text/xml")


class MissingFile(LoomError):
    """A multipart upload without its ``file`` field."""

    status = 422
    title = "Missing file"


async def _design_upload(request: Request) -> tuple[bytes, str | None]:
    media = media_type(request)
    if media == "multipart/form-data":
        form = await request.form()
        upload = form.get("file")
        if not isinstance(upload, UploadFile):
            raise MissingFile(
                "send the design in the form field 'file'", field="file", location="form"
            )
        stem = (upload.filename or "").rsplit("/", 1)[-1].rsplit(".", 1)[0] or None
        return await upload.read(), stem
    if media in _RAW_TYPES:
        return await request.body(), None
    raise UnsupportedMediaType(
        f"content type {media or 'none'!r} is not accepted; send Loom JSON "
        "(application/json), KBL/VEC (application/xml) or a multipart field 'file'",
        field="content-type",
        location="header",
    )


def _import(content: bytes, name: str | None, settings: Any) -> dict[str, Any]:
    """The stored fields of an upload, read in a child process (see service.jobs.kinds.designs)."""
    return in_child(
        import_design, content, name, settings.resolved_xsd_dir(), settings.max_upload_bytes
    )


_SAME: dict[int | str, dict[str, Any]] = {
    200: {
        "model": TopologyCreated,
        "description": "The same content is already stored under this name: its version",
    }
}


def _created(row: TopologyVersion) -> TopologyCreated:
    return TopologyCreated(
        id=row.topology_id,
        version=row.version,
        created_at=row.created_at,
        summary=TopologySummaryReport.model_validate(row.summary),
        warnings=row.warnings,
    )


@router.post(
    "",
    status_code=201,
    response_model=TopologyCreated,
    responses=_SAME,
    summary="Store a design: Loom JSON, KBL or VEC (raw body or multipart field `file`); "
    "the same content under the same name answers the stored design (200)",
    openapi_extra=_DESIGN_BODY,
)
async def create_topology(
    request: Request,
    response: Response,
    session: SessionDep,
    settings: SettingsDep,
    tenant: TenantDep,
) -> TopologyCreated:
    content, stem = await _design_upload(request)

    def work() -> tuple[TopologyVersion, bool]:
        fields = _import(content, stem, settings)
        same = storage.find_identical(
            session=session, tenant=tenant, name=fields["name"], content_hash=fields["content_hash"]
        )
        if same is not None:
            return same, False
        return storage.create_topology(session=session, tenant=tenant, **fields), True

    row, new = await off_loop(work)
    response.headers["Location"] = f"/v1/topologies/{row.topology_id}"
    if not new:
        response.status_code = 200
    return _created(row)


@router.get(
    "",
    response_model=TopologiesPublic,
    summary="List designs (paged), optionally those of one name and/or part number",
)
def list_topologies(
    session: SessionDep,
    tenant: TenantDep,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=MAX_INT)] = 0,
    name: Annotated[
        str | None,
        Query(min_length=1, max_length=MAX_NAME, description="Exactly this name (latest version)"),
    ] = None,
    part_number: Annotated[
        str | None,
        Query(
            min_length=1,
            max_length=MAX_NAME,
            description="Exactly this part number (latest version; from KBL/VEC or the JSON)",
        ),
    ] = None,
) -> TopologiesPublic:
    count, rows = storage.list_topologies(
        session=session,
        tenant=tenant,
        limit=limit,
        offset=offset,
        name=name,
        part_number=part_number,
    )
    return TopologiesPublic(
        count=count,
        items=[
            TopologyListItem(
                id=t.id,
                name=t.name,
                part_number=t.part_number,
                latest_version=t.latest_version,
                created_at=t.created_at,
                summary=TopologySummaryReport.model_validate(v.summary),
            )
            for t, v in rows
        ],
    )


@router.get(
    "/{topology_id}", response_model=TopologyPublic, summary="A design (latest or ?version=)"
)
def get_topology(
    topology_id: str,
    session: SessionDep,
    tenant: TenantDep,
    version: Annotated[int | None, Query(ge=1, le=MAX_INT)] = None,
) -> TopologyPublic:
    topology, row = storage.get_version(
        session=session, tenant=tenant, topology_id=topology_id, version=version
    )
    return TopologyPublic(
        **_created(row).model_dump(), latest_version=topology.latest_version, topology=row.document
    )


@router.put(
    "/{topology_id}",
    status_code=201,
    response_model=TopologyCreated,
    responses={200: {**_SAME[200], "description": "Equal to the latest version: that version"}},
    summary="Store a new version of a design (versions are immutable); one equal to the "
    "latest answers it (200)",
    openapi_extra=_DESIGN_BODY,
)
async def put_topology(
    topology_id: str,
    request: Request,
    response: Response,
    session: SessionDep,
    settings: SettingsDep,
    tenant: TenantDep,
) -> TopologyCreated:
    content, stem = await _design_upload(request)

    def work() -> tuple[TopologyVersion, bool]:
        storage.get_topology(session=session, tenant=tenant, topology_id=topology_id)
        fields = _import(content, stem, settings)
        return storage.new_version(
            session=session, tenant=tenant, topology_id=topology_id, **fields
        )

    row, new = await off_loop(work)
    if not new:
        response.status_code = 200
    return _created(row)


@router.delete(
    "/{topology_id}",
    status_code=204,
    summary="Delete a design (409 while results use it; force=true hides it and keeps it)",
)
def delete_topology(
    topology_id: str,
    session: SessionDep,
    tenant: TenantDep,
    force: bool = False,
) -> Response:
    storage.delete_topology(session=session, tenant=tenant, topology_id=topology_id, force=force)
    return Response(status_code=204)


def _tolerance(value: float | None, name: str) -> float | None:
    if value is not None and not math.isfinite(value):
        raise InvalidTopology(f"{name} must be finite", field=name, location="query")
    return value


@router.get(
    "/{topology_id}/uniqueness",
    response_model=UniquenessReport,
    response_model_exclude_none=True,
    response_class=Response,
    responses={200: {"content": {"application/json": {}}, "model": UniquenessReport}},
    summary="ζ, automorphisms and orbits; with a tolerance, zeta_feature and ambiguous",
)
async def get_uniqueness(
    topology_id: str,
    request: Request,
    session: SessionDep,
    tenant: TenantDep,
    length_tol: Annotated[float | None, Query(ge=0, description="metres")] = None,
    length_rel_tol: Annotated[float | None, Query(ge=0, description="fraction")] = None,
    diameter_tol: Annotated[float | None, Query(ge=0, description="metres")] = None,
    version: Annotated[int | None, Query(ge=1, le=MAX_INT)] = None,
) -> Response:
    # One light indexed lookup, run on the loop: cheaper than a thread hop. The
    # report of an immutable version is cached as its JSON; the work of a miss
    # (reading the document, parsing, computing) goes to a worker thread.
    number = storage.resolve_version(
        session=session, tenant=tenant, topology_id=topology_id, version=version
    )
    session.close()  # never hold a pooled connection across an await
    tolerances = Tolerances(
        length_abs=_tolerance(length_tol, "length_tol"),
        length_rel=_tolerance(length_rel_tol, "length_rel_tol"),
        diameter=_tolerance(diameter_tol, "diameter_tol"),
    )
    key = ("uniqueness", topology_id, number, tolerances)
    cache = request.app.state.cache
    body = cache.peek(key)
    if body is None:

        def in_a_child() -> bytes | None:
            """A large design's report, computed in a child from the stored text."""
            with request.app.state.sessions() as fresh:
                _, row = storage.get_version(
                    session=fresh, tenant=tenant, topology_id=topology_id, version=number
                )
                if row.summary.get("segments", 0) <= CHILD_SEGMENTS:
                    return None
                text = storage.document_text(session=fresh, topology_id=topology_id, version=number)
                warnings, source_format = list(row.warnings), row.source_format
            return in_child(
                uniqueness_json, (topology_id, number), text, warnings, source_format, tolerances
            )

        def load() -> tuple[ImportResult, UniquenessBasis]:
            with request.app.state.sessions() as fresh:
                _, row = storage.get_version(
                    session=fresh, tenant=tenant, topology_id=topology_id, version=number
                )
                spec = HarnessTopology.model_validate(row.document)
                imported = ImportResult(spec, tuple(row.warnings), row.source_format, None)
            return imported, uniqueness_basis(imported)  # a cycle is refused here

        def compute() -> bytes:
            large = in_a_child()
            if large is not None:
                return large
            # The tolerance-independent part is shared by every tolerance asked.
            imported, basis = cache.get(("uniqueness-basis", topology_id, number), load)
            report = uniqueness_report(imported, tolerances=tolerances, basis=basis)
            return report.model_dump_json(exclude_none=True).encode()

        body = await off_loop(cache.get, key, compute)
    return Response(body, media_type="application/json")
