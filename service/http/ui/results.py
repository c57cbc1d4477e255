"""Results by part number (``/ui/results``), a result's page (``/ui/results/{id}``) and its
overlay image, all through :mod:`service.store.storage` with the caller's tenant."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Query, Response
from fastapi.responses import HTMLResponse
from sqlalchemy.orm import Session

from schemas.errors import LoomError
from service.http.api.common import LABEL_MAX, MAX_INT
from service.http.api.results import get_overlay
from service.http.deps import SessionDep, TenantDep
from service.http.ui.html import esc, number, page, table
from service.http.ui.match_view import match_html
from service.http.ui.problems import problem_page
from service.http.ui.scene_view import scene_html
from service.jobs.kinds.scene import designed_routes
from service.jobs.requests import SceneRequest
from service.store import storage
from service.store.db import Job, Result

__all__ = ["router"]

router = APIRouter()
_SHOWN = 20_000  # characters of a result without a page of its own


def _outcome(result: Result) -> str:
    content = result.content or {}
    if "cost" in content:
        return f"cost {number(content.get('cost'), 4)}, margin {number(content.get('margin'), 4)}"
    if "network" in content:
        return (
            f"{content.get('cables_identified', 0)} of {content.get('cables_designed', 0)} cables"
        )
    return ""


@router.get("/results", response_class=HTMLResponse, summary="Results by part number")
def result_list(
    session: SessionDep,
    tenant: TenantDep,
    part_id: Annotated[str | None, Query(max_length=LABEL_MAX)] = None,
    topology_id: Annotated[str | None, Query(max_length=36)] = None,
    offset: Annotated[int, Query(ge=0, le=MAX_INT)] = 0,
) -> HTMLResponse:
    count, rows = storage.list_results(
        session=session,
        tenant=tenant,
        part_id=part_id or None,
        topology_id=topology_id or None,
        limit=50,
        offset=offset,
    )
    lines = [
        [
            f'<a href="/ui/results/{esc(r.id)}">{esc(r.id[:8])}</a>',
            esc(r.kind),
            esc(r.part_id or "—"),
            f'<a href="/ui/designs/{esc(r.topology_id)}">{esc(r.topology_id[:8])}</a>'
            if r.topology_id
            else "—",
            esc(r.measurement_id or "—"),
            esc(r.finished_at.strftime("%Y-%m-%d %H:%M:%S")),
            _outcome(r),
        ]
        for r in rows
    ]
    form = (
        '<form method="get" action="/ui/results" class="tolerance"><label>Part number '
        f'<input name="part_id" value="{esc(part_id or "")}"></label> '
        '<button type="submit">Show</button></form>'
    )
    body = (
        form
        + f"<p>{count} result(s).</p>"
        + table(
            ["Result", "Kind", "Part number", "Design", "Measurement", "Finished", "Outcome"],
            lines,
            css="results",
        )
    )
    return HTMLResponse(page("Results", body))


def _designed(session: Session, tenant: str, result: Result) -> list[Any]:
    """A scene's designed routes: those its request sent, else its design's (none if gone)."""
    job = session.get(Job, result.job_id)
    if job is None or job.tenant != tenant:
        return []
    document: dict[str, Any] = {}
    if result.topology_id is not None:
        try:
            _, row = storage.get_version(
                session=session,
                tenant=tenant,
                topology_id=result.topology_id,
                version=result.topology_version,
            )
            document = row.document
        except LoomError:
            document = {}
    try:
        return designed_routes(document, SceneRequest.from_json(job.request))
    except (LoomError, KeyError, TypeError, ValueError):
        return []


@router.get("/results/{result_id}", response_class=HTMLResponse, summary="A result's page")
def result_page(result_id: str, session: SessionDep, tenant: TenantDep) -> HTMLResponse:
    try:
        result = storage.get_result(session=session, tenant=tenant, result_id=result_id)
    except LoomError as exc:
        return problem_page(exc)
    content = result.content or {}
    design = (
        f'<a href="/ui/designs/{esc(result.topology_id)}">{esc(result.topology_id)}</a> '
        f"v{esc(result.topology_version)}"
        if result.topology_id
        else "—"
    )
    facts = table(
        ["Kind", "Part number", "Measurement", "Design", "Station", "Finished"],
        [
            [
                esc(result.kind),
                esc(result.part_id or "—"),
                esc(result.measurement_id or "—"),
                design,
                esc(result.station_id or "—"),
                esc(result.finished_at.strftime("%Y-%m-%d %H:%M:%S")),
            ]
        ],
    )
    overlay = ""
    if result.overlay_png is not None:
        overlay = (
            '<figure class="overlay"><img id="overlay" alt="overlay of the result" '
            f'src="/ui/results/{esc(result.id)}/overlay.png"></figure>'
        )
    scripts: tuple[str, ...] = ()
    if "network" in content:
        detail = scene_html(content, _designed(session, tenant, result))
        scripts = ("scene3d.js",)
    elif "assignment" in content:
        detail = match_html(content)
    else:
        text = json.dumps(content, indent=1)
        detail = (
            f"<h2>Content</h2><pre>{esc(text[:_SHOWN])}{'…' if len(text) > _SHOWN else ''}</pre>"
        )
    body = facts + overlay + detail
    return HTMLResponse(page(f"Result {result.id[:8]}", body, scripts=scripts))


@router.get(
    "/results/{result_id}/overlay.png",
    response_class=Response,
    summary="A result's overlay image, for the viewer's session",
)
def result_overlay(result_id: str, session: SessionDep, tenant: TenantDep) -> Response:
    return get_overlay(result_id, session, tenant)
