"""The viewer's stylesheet and script, read from this package (no CDN, no build step)."""

from __future__ import annotations

from importlib import resources

from fastapi import APIRouter, Response

from schemas.errors import NotFound

__all__ = ["ASSETS", "router"]

#: The files under ``static/`` that may be served, and their media types.
ASSETS = {"ui.css": "text/css", "scene3d.js": "text/javascript"}

router = APIRouter()


@router.get("/static/{name}", response_class=Response, summary="A viewer asset")
def asset(name: str) -> Response:
    if name not in ASSETS:
        raise NotFound(f"no viewer asset {name!r}", field="name", location="path")
    data = resources.files(__package__).joinpath("static", name).read_bytes()
    return Response(
        data,
        media_type=ASSETS[name],
        headers={"cache-control": "public, max-age=3600"},
    )
