"""The published OpenAPI document, made to tell the truth about the server.

FastAPI builds the document from the routes; two things it leaves wrong are mended here, once:

* request bodies declared by hand (``openapi_extra``) embed pydantic's JSON Schema, whose nested
  models sit in a local ``$defs`` and are referenced as ``#/$defs/Name`` — a pointer into the
  document's root, where nothing is. They are hoisted into ``components/schemas`` and the
  references rewritten, so every ``$ref`` resolves.
* create operations gain OpenAPI ``links`` (the id they answer → the operations on it), so a
  client, or a stateful fuzzer, can follow a design to its versions, uniqueness and matches, and
  a match to its result or job.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

__all__ = ["LINKS", "install_openapi", "truthful_openapi"]

_LOCAL_DEFS = "#/$defs/"
_COMPONENTS = "#/components/schemas/"

_TOPOLOGY = "/v1/topologies/{topology_id}"
_STATION = "/v1/stations/{station_id}"
_RESULT = "/v1/results/{result_id}"
_JOB = "/v1/jobs/{job_id}"

#: ``(method, path, status) → {link name: (method, path, {parameter: runtime expression})}``.
LINKS: dict[tuple[str, str, str], dict[str, tuple[str, str, dict[str, str]]]] = {
    ("post", "/v1/topologies", "201"): {
        "GetTopology": ("get", _TOPOLOGY, {"topology_id": "$response.body#/id"}),
        "PutTopology": ("put", _TOPOLOGY, {"topology_id": "$response.body#/id"}),
        "DeleteTopology": ("delete", _TOPOLOGY, {"topology_id": "$response.body#/id"}),
        "GetUniqueness": ("get", f"{_TOPOLOGY}/uniqueness", {"topology_id": "$response.body#/id"}),
        "CreateMatch": ("post", f"{_TOPOLOGY}/matches", {"topology_id": "$response.body#/id"}),
        "ListResults": ("get", "/v1/results", {"topology_id": "$response.body#/id"}),
        "CreateScene": ("post", "/v1/scenes", {"topology_id": "$response.body#/id"}),
    },
    ("put", _TOPOLOGY, "201"): {
        "GetTopologyVersion": (
            "get",
            _TOPOLOGY,
            {"topology_id": "$response.body#/id", "version": "$response.body#/version"},
        ),
    },
    ("post", f"{_TOPOLOGY}/matches", "200"): {
        "GetResult": ("get", _RESULT, {"result_id": "$response.body#/id"}),
        "GetOverlay": ("get", f"{_RESULT}/overlay.png", {"result_id": "$response.body#/id"}),
    },
    ("post", f"{_TOPOLOGY}/matches", "202"): {
        "GetJob": ("get", _JOB, {"job_id": "$response.body#/job_id"}),
    },
    ("post", "/v1/instances", "200"): {
        "GetResult": ("get", _RESULT, {"result_id": "$response.body#/id"}),
        "GetOverlay": ("get", f"{_RESULT}/overlay.png", {"result_id": "$response.body#/id"}),
    },
    ("post", "/v1/scenes", "202"): {
        "GetJob": ("get", _JOB, {"job_id": "$response.body#/job_id"}),
    },
    ("get", _JOB, "200"): {
        "GetResult": ("get", _RESULT, {"result_id": "$response.body#/result_id"}),
    },
    ("post", "/v1/stations", "201"): {
        "GetStation": ("get", _STATION, {"station_id": "$response.body#/id"}),
        "PutStation": ("put", _STATION, {"station_id": "$response.body#/id"}),
        "DeleteStation": ("delete", _STATION, {"station_id": "$response.body#/id"}),
        "GetBackground": (
            "get",
            f"{_STATION}/background.png",
            {"station_id": "$response.body#/id"},
        ),
    },
}


def truthful_openapi(spec: dict[str, Any]) -> dict[str, Any]:
    """``spec`` with nested ``$defs`` hoisted into ``components/schemas`` and links added."""
    schemas = spec.setdefault("components", {}).setdefault("schemas", {})
    spec["paths"] = _hoist(spec.get("paths", {}), schemas)
    _add_links(spec)
    return spec


def install_openapi(app: FastAPI) -> None:
    """Serve :func:`truthful_openapi` of the app's generated document (built once, cached)."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = truthful_openapi(
                get_openapi(
                    title=app.title,
                    version=app.version,
                    openapi_version=app.openapi_version,
                    summary=app.summary,
                    description=app.description,
                    routes=app.routes,
                )
            )
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def _hoist(node: Any, schemas: dict[str, Any]) -> Any:
    """A copy of ``node`` without local ``$defs`` (moved into ``schemas``), refs rewritten."""
    if isinstance(node, list):
        return [_hoist(item, schemas) for item in node]
    if not isinstance(node, dict):
        return node
    out: dict[str, Any] = {}
    for key, value in node.items():
        if key == "$defs":
            for name, definition in value.items():
                hoisted = _hoist(definition, schemas)
                if schemas.setdefault(name, hoisted) != hoisted:
                    raise ValueError(f"two different schemas are named {name!r}")
        elif key == "$ref" and isinstance(value, str) and value.startswith(_LOCAL_DEFS):
            out[key] = _COMPONENTS + value.removeprefix(_LOCAL_DEFS)
        else:
            out[key] = _hoist(value, schemas)
    return out


def _add_links(spec: dict[str, Any]) -> None:
    paths = spec["paths"]
    for (method, path, status), links in LINKS.items():
        response = paths[path][method]["responses"][status]
        response["links"] = {
            name: {"operationId": paths[p][m]["operationId"], "parameters": parameters}
            for name, (m, p, parameters) in links.items()
        }
