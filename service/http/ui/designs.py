"""The design list (``/ui/``) and a design's page (``/ui/designs/{id}?length_tol=…``).

ζ, ζ_feature and the ambiguous groups come from the API's own uniqueness endpoint
(:func:`service.http.api.topologies.get_uniqueness`: its cache, its child process for large
designs, its checks), called in-process; designs come from :mod:`service.store.storage`.
Without a tolerance the page shows what topology alone leaves ambiguous (the orbits with more
than one segment: features not compared); with one, the groups that also look alike.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import HTMLResponse
from sqlalchemy.orm import Session

from schemas.errors import LoomError
from service.http.api.common import MAX_INT
from service.http.api.topologies import get_uniqueness
from service.http.deps import SessionDep, TenantDep
from service.http.ui.html import esc, number, page, table
from service.http.ui.problems import problem_page
from service.http.ui.tree_svg import GROUP_COLOURS, MAX_DRAWN, tree_svg
from service.store import storage

__all__ = ["router"]

router = APIRouter()

Tolerance = Annotated[str | None, Query(max_length=40, description="metres")]


class BadTolerance(LoomError):
    """A tolerance typed into the form that is not a number of metres ≥ 0."""

    status = 422
    title = "Invalid tolerance"


def parse_tolerance(text: str | None) -> float | None:
    """The typed ``length_tol`` in metres (blank: none)."""
    if text is None or not text.strip():
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value < 0:
        raise BadTolerance(
            f"length_tol must be a number of metres ≥ 0, not {text!r}",
            field="length_tol",
            location="query",
        )
    return value


async def uniqueness_of(
    request: Request, session: Session, tenant: str, topology_id: str, tol: float | None
) -> dict[str, Any]:
    """The API's uniqueness report of a design's latest version at ``length_tol=tol``."""
    answer = await get_uniqueness(
        topology_id,
        request,
        session,
        tenant,
        length_tol=tol,
        length_rel_tol=None,
        diameter_tol=None,
        version=None,
    )
    return json.loads(bytes(answer.body))


def part_number(topology: Any, version: Any) -> str | None:
    """The design's part number, where the design (or its summary) has one."""
    return getattr(topology, "part_number", None) or (version.summary or {}).get("part_number")


def _tolerance_form(action: str, tol: str | None) -> str:
    return (
        f'<form method="get" action="{esc(action)}" class="tolerance">'
        '<label>Length tolerance (m) <input name="length_tol" inputmode="decimal" '
        f'value="{esc(tol or "")}" placeholder="e.g. 0.01"></label> '
        '<button type="submit">Apply</button></form>'
    )


@router.get("/", response_class=HTMLResponse, summary="The design list")
async def design_list(
    request: Request,
    session: SessionDep,
    tenant: TenantDep,
    length_tol: Tolerance = None,
    offset: Annotated[int, Query(ge=0, le=MAX_INT)] = 0,
) -> HTMLResponse:
    try:
        tol = parse_tolerance(length_tol)
    except LoomError as exc:
        return problem_page(exc)
    count, rows = storage.list_topologies(session=session, tenant=tenant, limit=50, offset=offset)
    keep = f"?length_tol={esc(length_tol)}" if tol is not None else ""
    lines = []
    for topology, version in rows:
        report = await uniqueness_of(request, session, tenant, topology.id, tol)
        lines.append(
            [
                f'<a href="/ui/designs/{esc(topology.id)}{keep}">{esc(topology.name)}</a>',
                esc(part_number(topology, version) or "—"),
                number(topology.latest_version),
                number(version.summary.get("segments")),
                number(report["zeta"]),
                number(report.get("zeta_feature")) if tol is not None else "type a tolerance",
            ]
        )
    more = ""
    if offset + len(rows) < count:
        more = f'<p><a href="/ui/?offset={offset + 50}{keep.replace("?", "&")}">next page</a></p>'
    body = (
        f"<p>{count} design(s). ζ: the share of segments topology alone identifies; "
        "ζ_feature: the share also told apart by length at the tolerance below.</p>"
        + _tolerance_form("/ui/", length_tol)
        + table(
            ["Design", "Part number", "Versions", "Segments", "ζ", "ζ_feature"],
            lines,
            css="designs",
        )
        + more
    )
    return HTMLResponse(page("Designs", body))


def _groups_list(groups: list[list[str]], lengths: dict[str, Any], tol: float | None) -> str:
    """The branches a designer must mark or lengthen: one item per ambiguity class."""
    if not groups:
        return '<p class="ok">Every segment is told apart at this tolerance.</p>'
    advice = (
        "lengths within the tolerance: lengthen one (by more than "
        f"{tol:g} m) or mark them (colour, label)"
        if tol is not None
        else "topology alone cannot tell these apart: type a tolerance to see which lengths do"
    )
    items = []
    for i, group in enumerate(groups):
        swatch = GROUP_COLOURS[i % len(GROUP_COLOURS)]
        members = ", ".join(
            f"{esc(s)} ({number(lengths.get(s), 3, 'm')})" if lengths.get(s) else esc(s)
            for s in group
        )
        items.append(
            f'<li data-group="{i}"><span class="swatch" style="background:{swatch}"></span>'
            f"{members} — {esc(advice)}</li>"
        )
    return f'<ol class="groups">{"".join(items)}</ol>'


@router.get("/designs/{topology_id}", response_class=HTMLResponse, summary="A design's page")
async def design_page(
    topology_id: str,
    request: Request,
    session: SessionDep,
    tenant: TenantDep,
    length_tol: Tolerance = None,
) -> HTMLResponse:
    try:
        tol = parse_tolerance(length_tol)
        topology, version = storage.get_version(
            session=session, tenant=tenant, topology_id=topology_id
        )
        document, summary = version.document, version.summary
        report = await uniqueness_of(request, session, tenant, topology_id, tol)
    except LoomError as exc:
        return problem_page(exc)
    ambiguous = report.get("ambiguous")
    groups = ambiguous if ambiguous is not None else [o for o in report["orbits"] if len(o) > 1]
    scale = 1e-3 if document.get("units") == "mm" else 1.0
    lengths = {
        s["id"]: None if s.get("length") is None else s["length"] * scale
        for s in document.get("segments", [])
    }
    facts = table(
        ["Part number", "Version", "Segments", "Total length", "ζ", "Automorphisms", "ζ_feature"],
        [
            [
                esc(part_number(topology, version) or "—"),
                f"{version.version} of {topology.latest_version}",
                number(summary.get("segments")),
                number(summary.get("total_length_m"), 3, "m"),
                number(report["zeta"]),
                esc(report["automorphisms"]),
                number(report.get("zeta_feature")) if tol is not None else "—",
            ]
        ],
    )
    at = f"length tolerance {tol:g} m" if tol is not None else "topology alone (no tolerance)"
    if len(lengths) > MAX_DRAWN:
        drawing = f"<p>{len(lengths)} segments: too many to draw; the groups are listed.</p>"
    else:
        drawing = f'<div class="drawing">{tree_svg(document, groups, ambiguous=True)}</div>'
    body = (
        facts
        + _tolerance_form(f"/ui/designs/{topology_id}", length_tol)
        + f"<h2>The design at {esc(at)}</h2>"
        + '<p class="legend">Grey: told apart. A colour: one ambiguity class (its segments '
        "look alike and a camera may exchange them).</p>"
        + drawing
        + "<h2>Branches to mark or lengthen</h2>"
        + _groups_list(groups, lengths, tol)
        + f'<p><a href="/ui/results?topology_id={esc(topology_id)}">Results of this design</a>'
        "</p>"
    )
    return HTMLResponse(page(str(topology.name), body))
