"""The scene job: uploaded views (+ surfaces, + designed routes) → network and identification.

Runs in a job worker (``WORKS["scene"]``) from what :mod:`service.http.api.scenes` stored: the
topology version document (``{}`` without one; its ``routes``, when it carries designed
routes), the request (the manifest of the uploaded files and the options) and the files.

Bad input in one view — an undecodable image, a pose that is not rigid, rays that miss every
surface — is reported for that view (``network.views[i].problem``) and the rest of the scene
is processed; the job fails only when nothing usable is left.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path, PurePath
from typing import Any

from pydantic import TypeAdapter, ValidationError

from schemas.errors import LoomError
from schemas.scene import DesignedRoute
from service.jobs.kinds.uploads import image_limit
from service.jobs.requests import SceneRequest, SceneViewFiles

__all__ = ["SceneInputError", "designed_routes", "run_scene"]

_ROUTES = TypeAdapter(list[DesignedRoute])
_SUFFIX = re.compile(r"\.[a-z0-9]{1,8}")


class SceneInputError(LoomError):
    """A scene request that cannot be run (no views, no surface, bad routes)."""

    status = 422
    title = "Invalid scene input"


def designed_routes(document: dict[str, Any], request: SceneRequest) -> list[DesignedRoute]:
    """The designed routes: those sent with the request, else the topology version's.

    Raises
    ------
    SceneInputError
        Routes that do not validate as ``[DesignedRoute, …]``.
    """
    raw = request.routes
    if raw is None:
        raw = document.get("routes") or []
    try:
        return _ROUTES.validate_python(raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        raise SceneInputError(
            f"designed routes: {first['msg']} at {where}", field=f"routes.{where}", location="form"
        ) from None


def run_scene(
    document: dict[str, Any], request: dict[str, Any], files: dict[str, bytes]
) -> tuple[dict[str, Any], bytes | None]:
    """Build the scene route network (and identify the designed cables); content and a PNG
    of the designed and estimated routes (``None`` without a design)."""
    from perception.scene import SceneView, failed_view, to_schema
    from perception.scene import run_scene as scene_pipeline

    scene = SceneRequest.from_json(request)
    designed = designed_routes(document, scene)
    surfaces, label = _surfaces(scene, files, designed)
    views: list[Any] = []
    for entry in scene.views:
        name = entry.name
        try:
            views.append(SceneView(name, *_view(entry, files, scene.principal_point)))
        except LoomError as exc:
            views.append(failed_view(name, str(exc)))
    if not views:
        raise SceneInputError(
            "send at least one view (image + pose)", field="image", location="form"
        )
    net, found = scene_pipeline(views, surfaces, designed=designed or None)
    result = to_schema(net, found, surface=label)
    overlay = None
    if found:
        overlay = _plot(net, found, designed)
    return result.model_dump(mode="json"), overlay


def _view(entry: SceneViewFiles, files: dict[str, bytes], principal_point: str) -> tuple[Any, ...]:
    from perception.image.io import read_image
    from perception.image.masks import color_mask, given_mask
    from perception.scene import read_holo_pose

    name = entry.name
    limit = image_limit(None)  # LOOM_MAX_PIXELS, checked from each file's header
    image = read_image(files[entry.image], field=f"{name}.image", max_pixels=limit)
    camera = read_holo_pose(
        files[entry.pose],
        width=image.shape[1],
        height=image.shape[0],
        principal_point=principal_point,
        field=f"{name}.pose",
    )
    if entry.mask:
        mask = given_mask(
            files[entry.mask],
            shape=image.shape[:2],
            allow_empty=True,
            field=f"{name}.mask",
            max_pixels=limit,
        )
    else:
        mask = color_mask(image, allow_empty=True, field=f"{name}.image")
    return image, mask, camera


def _surfaces(
    request: SceneRequest, files: dict[str, bytes], designed: list[DesignedRoute]
) -> tuple[Any, str]:
    from perception.scene import InvalidSurface, Surfaces, labd_cylinder, read_mesh, ribbons

    kind = request.surface
    if kind == "none":
        return None, "none"
    if kind == "cylinder":
        return Surfaces((labd_cylinder(),), label="cylinder"), "cylinder"
    if kind == "ribbon":
        if not designed:
            raise SceneInputError(
                "surface 'ribbon' needs designed routes (a topology with routes, or 'routes')",
                field="surface",
                location="form",
            )
        meshes = ribbons([(d.id, d.polyline) for d in designed], orientation="wall")
        return Surfaces(tuple(meshes), label="ribbon", opaque=False), "ribbon"
    # uploaded meshes: each loads or is named in the error; none loading is an error
    meshes = []
    problems = []
    with tempfile.TemporaryDirectory(prefix="loom-mesh-") as folder:
        for index, entry in enumerate(request.surfaces):
            path = Path(folder) / _safe_name(index, entry.name)
            path.write_bytes(files[entry.file])
            try:
                meshes.append(read_mesh(path, name=entry.name))
            except InvalidSurface as exc:
                problems.append(str(exc).replace(folder, "<upload>"))
    if not meshes:
        detail = "; ".join(problems) or "no mesh file was sent"
        raise SceneInputError(
            f"no laying surface could be loaded: {detail}", field="surface", location="form"
        )
    label = ", ".join(m.name for m in meshes)
    if problems:
        label += f" (not loaded: {'; '.join(problems)})"
    return Surfaces(tuple(meshes), label=label), label


def _safe_name(index: int, sent: str) -> str:
    """The file name a sent mesh is read from: its position and its suffix only (the sent
    name, be it ``..`` or ``/etc/x.obj``, is only ever a label)."""
    suffix = PurePath(sent).suffix.lower()
    return f"mesh-{index}{suffix if _SUFFIX.fullmatch(suffix) else ''}"


def _plot(net: Any, found: Any, designed: list[DesignedRoute]) -> bytes:
    from perception.scene import scene_png

    return scene_png(net, found, designed)
