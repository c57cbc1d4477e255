"""A scene result as a page: designed and estimated routes in 3D, each cable's deviation.

The routes go to the page as JSON (``<script type="application/json" id="scene-data">``) and
``scene3d.js`` draws them as an orthographic SVG projection the viewer drags to rotate. Each
cable's deviation profile ([CVF-DLO] §IV-D: distance from the designed centreline to its route,
along the design) is a small server-drawn SVG chart with the tolerance and the excursions.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from service.http.ui.html import esc, number, table

__all__ = ["deviation_svg", "scene_data", "scene_html"]

_MAX_POINTS = 200  # per polyline sent to the page: enough for a picture
_W, _H, _M = 360.0, 140.0, 34.0


def _thin(points: Sequence[Sequence[float]]) -> list[list[float]]:
    step = max(1, -(-len(points) // _MAX_POINTS))
    kept = list(points[::step])
    if points and kept[-1] is not points[-1]:
        kept.append(points[-1])
    return [[round(float(c), 5) for c in p] for p in kept]


def scene_data(content: Mapping[str, Any], designed: Sequence[Any]) -> dict[str, Any]:
    """What the 3D view draws: the designed centrelines and each identified cable's route."""
    routes = {r["id"]: r for r in content.get("network", {}).get("routes", [])}
    estimated = []
    for cable in content.get("identification") or []:
        route = routes.get(cable.get("route"))
        if route is not None:
            estimated.append(
                {"id": cable["cable"], "route": route["id"], "points": _thin(route["polyline"])}
            )
    return {
        "designed": [{"id": d.id, "points": _thin(d.polyline)} for d in designed],
        "estimated": estimated,
    }


def deviation_svg(cable: str, profile: Mapping[str, Any]) -> str:
    """Distance (mm) against arc length (m): the profile, the tolerance, the excursions."""
    s, d = profile.get("s") or [], profile.get("distance") or []
    tolerance = float(profile.get("tolerance") or 0.0)
    if not s or len(s) != len(d):
        return "<p>No deviation profile.</p>"
    s_max = max(max(s), 1e-9)
    d_max = max(max(d), tolerance, 1e-9) * 1.1

    def x(v: float) -> float:
        return _M + (_W - 2 * _M) * v / s_max

    def y(v: float) -> float:
        return _H - _M + (2 * _M - _H) * v / d_max

    line = " ".join(f"{x(a):.1f},{y(b):.1f}" for a, b in zip(s, d, strict=True))
    bands = "".join(
        f'<rect class="excursion" x="{x(e["start"]):.1f}" y="{_M / 2:.1f}" '
        f'width="{max(x(e["stop"]) - x(e["start"]), 1):.1f}" height="{_H - 1.5 * _M:.1f}"/>'
        for e in profile.get("excursions") or []
    )
    return (
        f'<svg class="deviation" data-cable="{esc(cable)}" width="{_W:.0f}" height="{_H:.0f}" '
        f'viewBox="0 0 {_W:.0f} {_H:.0f}" role="img" '
        f'aria-label="deviation of {esc(cable)}">{bands}'
        f'<line class="axis" x1="{_M}" y1="{_H - _M}" x2="{_W - _M}" y2="{_H - _M}"/>'
        f'<line class="axis" x1="{_M}" y1="{_M / 2}" x2="{_M}" y2="{_H - _M}"/>'
        f'<line class="tolerance" x1="{_M}" y1="{y(tolerance):.1f}" x2="{_W - _M}" '
        f'y2="{y(tolerance):.1f}"/>'
        f'<polyline class="profile" points="{line}"/>'
        f'<text x="{_M}" y="{_H - 8}">0</text>'
        f'<text x="{_W - _M}" y="{_H - 8}" text-anchor="end">{s_max:.2f} m along the design'
        "</text>"
        f'<text x="4" y="{_M / 2 + 4}">{d_max * 1e3:.0f} mm</text>'
        f'<text x="{_W - _M}" y="{y(tolerance) - 4:.1f}" text-anchor="end">tolerance '
        f"{tolerance * 1e3:.0f} mm</text></svg>"
    )


def scene_html(content: Mapping[str, Any], designed: Sequence[Any]) -> str:
    """The 3D view, the cables table and one deviation chart per cable."""
    network = content.get("network", {})
    cables = content.get("identification") or []
    data = json.dumps(scene_data(content, designed)).replace("</", "<\\/")
    facts = table(
        ["Surface", "Views", "Path3Ds", "Candidate routes", "Cables identified"],
        [
            [
                esc(network.get("surface")),
                number(len(network.get("views", []))),
                number(len(network.get("path3ds", []))),
                number(len(network.get("routes", []))),
                f"{content.get('cables_identified', 0)} of {content.get('cables_designed', 0)}",
            ]
        ],
    )
    view = (
        "<h2>Designed and estimated routes</h2>"
        '<p class="legend"><span class="key designed"></span> designed '
        '<span class="key estimated"></span> estimated (drag to rotate)</p>'
        '<div class="scene3d-controls"><button type="button" data-turn="-15,0">◀</button>'
        '<button type="button" data-turn="15,0">▶</button>'
        '<button type="button" data-turn="0,-15">▲</button>'
        '<button type="button" data-turn="0,15">▼</button></div>'
        '<svg id="scene3d" width="640" height="420" viewBox="0 0 640 420" role="img" '
        'aria-label="routes in 3D"></svg>'
        f'<script type="application/json" id="scene-data">{data}</script>'
        "<noscript>The 3D view needs JavaScript.</noscript>"
    )
    rows, charts = [], []
    for c in cables:
        rows.append(
            [
                esc(c.get("cable")),
                esc(c.get("route") or "—"),
                "yes" if c.get("identified") else "no",
                number(c.get("coverage"), 2),
                number(None if c.get("error_median") is None else c["error_median"] * 1e3, 1),
                number(None if c.get("error_p90") is None else c["error_p90"] * 1e3, 1),
            ]
        )
        if c.get("deviation"):
            charts.append(
                f"<figure><figcaption>Cable {esc(c.get('cable'))}</figcaption>"
                f"{deviation_svg(str(c.get('cable')), c['deviation'])}</figure>"
            )
    problems = [v for v in network.get("views", []) if v.get("problem")]
    notes = "".join(f"<li>{esc(v['name'])}: {esc(v['problem'])}</li>" for v in problems)
    return (
        facts
        + (f'<ul class="warnings">{notes}</ul>' if notes else "")
        + view
        + "<h2>Cables</h2>"
        + table(
            ["Cable", "Route", "Identified", "Coverage", "Median error (mm)", "p90 (mm)"],
            rows,
            css="cables",
        )
        + "<h2>Deviation from the design</h2>"
        + (f'<div class="charts">{"".join(charts)}</div>' if charts else "<p>No design.</p>")
    )
