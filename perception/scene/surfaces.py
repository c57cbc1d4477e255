"""Cable-laying surfaces and ray casting onto them ([CVF-DLO]_ §III-B).

[CVF-DLO]_ §III-B projects each DLO pixel along its camera ray onto *cable-laying surfaces* — the
virtual counterparts of the walls, floors and equipment cables are laid along — "treating
them as collider surfaces". :class:`Surfaces` is that collider: a set of named triangle
meshes in one :class:`open3d.t.geometry.RaycastingScene`, whose :meth:`Surfaces.cast` gives
the first hit of each ray.

Where the surfaces come from
----------------------------
* **Meshes** (:func:`read_mesh`): OBJ, PLY, STL, OFF, glTF/GLB and FBX, as far as
  open3d's tensor reader (ASSIMP) takes them; a scanned cabin.
* **Primitives**: :func:`plane_mesh` (a square, default 20 m a side) and
  :func:`cylinder_mesh` (open, no caps, 720 facets: the chord error at r = 1.2 m is
  0.01 mm), tessellated so that every kind of surface goes through one ray caster.
  :func:`labd_cylinder` is the data README's approximate LABD cabin (axis along world y
  through x = 0.120, z = −0.004, radius 1.211 m).
* **Design ribbons** (:func:`ribbon_mesh`): LABD's scanned cabin is not public, so a strip
  swept along each designed route stands in for the scan. It is ``width`` = 60 mm wide and
  centred on the route. Its cross direction ``w`` lies in the plane spanned by the route's
  tangent ``t`` and the direction ``r`` from the route to the cabin axis, orthogonal to
  ``t`` (``orientation="radial"``, the issue's wording): the strip is a fin standing on the
  wall. ``orientation="wall"`` turns it by 90° about the tangent (``w = t × r``), so it
  lies *on* the wall, facing the cabin axis, as a scanned bulkhead would; camera rays,
  which look at the wall, then meet it nearly square-on instead of grazing it. Where ``t``
  runs toward the axis (the plane is undefined) the cabin axis direction takes the place of
  ``r``. See ``docs/SCENES.md`` for the measured difference.

The ribbons are the only use of the design before identification: they say where a
surface is, not where a cable is; routes are still made from the images alone.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from schemas.errors import LoomError

__all__ = [
    "LABD_CYLINDER",
    "MESH_SUFFIXES",
    "RIBBON_WIDTH",
    "InvalidSurface",
    "Mesh",
    "RayHits",
    "Surfaces",
    "cylinder_mesh",
    "labd_cylinder",
    "plane_mesh",
    "read_mesh",
    "ribbon_mesh",
    "ribbons",
]

#: Width of a design ribbon (m).
RIBBON_WIDTH: Final = 0.060
#: The data README's approximate LABD cabin: axis point, axis direction, radius (m).
LABD_CYLINDER: Final = ((0.120, 0.0, -0.004), (0.0, 1.0, 0.0), 1.211)
#: File suffixes :func:`read_mesh` hands to open3d.
MESH_SUFFIXES: Final = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb", ".fbx")

Orientation = Literal["radial", "wall"]


class InvalidSurface(LoomError):
    """A cable-laying surface that cannot be loaded or has no triangles."""

    status = 422
    title = "Invalid cable-laying surface"


@dataclass(frozen=True, slots=True, eq=False)
class Mesh:
    """A named triangle mesh (metres, world frame).

    Attributes
    ----------
    name : str
    vertices : (V, 3) ndarray of float64
    triangles : (T, 3) ndarray of int64
        Vertex indices.
    """

    name: str
    vertices: NDArray[np.float64]
    triangles: NDArray[np.int64]

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(self.triangles, dtype=np.int64).reshape(-1, 3)
        if len(t) == 0:
            raise InvalidSurface(f"surface {self.name!r} has no triangles", field="surfaces")
        if not np.all(np.isfinite(v)):
            raise InvalidSurface(f"surface {self.name!r} has non-finite vertices", field="surfaces")
        if t.min() < 0 or t.max() >= len(v):
            raise InvalidSurface(
                f"surface {self.name!r} has triangles with vertex indices outside 0..{len(v) - 1}",
                field="surfaces",
            )
        v.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)


@dataclass(frozen=True, slots=True, eq=False)
class RayHits:
    """First hits of a batch of rays.

    Attributes
    ----------
    points : (N, 3) ndarray
        Hit points; NaN where the ray met nothing.
    distance : (N,) ndarray
        Distance along the ray (the directions are unit); ``inf`` on a miss.
    surface : (N,) ndarray of int
        Index of the hit mesh in :attr:`Surfaces.meshes`; −1 on a miss.
    normals : (N, 3) ndarray
        Unit normal of the hit triangle (zero on a miss).
    """

    points: NDArray[np.float64]
    distance: NDArray[np.float64]
    surface: NDArray[np.intp]
    normals: NDArray[np.float64]

    @property
    def hit(self) -> NDArray[np.bool_]:
        """Which rays met a surface.

        Returns
        -------
        (N,) ndarray of bool
        """
        return self.surface >= 0


@dataclass(frozen=True, slots=True, eq=False)
class Surfaces:
    """The collider: named meshes in one open3d ``RaycastingScene``.

    ``opaque`` surfaces (scans, walls, primitives) stop a ray at its first hit. Design
    ribbons are not: they mark where cables may lie, not what hides them, and a ribbon of a
    cable hanging in front of the wall must not swallow the rays of the cables behind it;
    for them the projection chooses among all of a ray's hits (:meth:`cast_all`).

    Raises
    ------
    InvalidSurface
        No mesh.
    """

    meshes: tuple[Mesh, ...]
    label: str = "surfaces"
    opaque: bool = True
    _scene: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        meshes = tuple(self.meshes)
        if not meshes:
            raise InvalidSurface("no cable-laying surface given", field="surfaces")
        object.__setattr__(self, "meshes", meshes)
        object.__setattr__(self, "_scene", _scene(meshes))

    def cast(self, origins: ArrayLike, directions: ArrayLike) -> RayHits:
        """The first surface hit of each ray ``origin + t·direction``, ``t > 0``.

        Parameters
        ----------
        origins : (3,) or (N, 3) array_like
            Ray origins (m): one shared, or one per ray.
        directions : (N, 3) array_like
            Unit directions.

        Returns
        -------
        RayHits
            First hits (cast in float32 by open3d).

        Examples
        --------
        >>> wall = Surfaces((plane_mesh((0, 0, 1), (0, 0, -1)),))
        >>> wall.cast((0, 0, 0), [[0, 0, 1], [0, 0, -1]]).distance.tolist()
        [1.0, inf]
        """
        import open3d as o3d

        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(origins, dtype=np.float64).reshape(-1, 3), d.shape)
        if len(d) == 0:
            empty = np.empty((0, 3))
            return RayHits(empty, np.empty(0), np.empty(0, np.intp), empty)
        rays = _tensor(np.hstack([o, d]).astype(np.float32))
        ans = self._scene.cast_rays(rays)
        t = ans["t_hit"].numpy().astype(np.float64)
        gid = ans["geometry_ids"].numpy().astype(np.int64)
        miss = ~np.isfinite(t) | (gid == o3d.t.geometry.RaycastingScene.INVALID_ID)
        gid[miss] = -1
        t[miss] = np.inf
        pts = o + d * np.where(miss, np.nan, t)[:, None]
        normals = ans["primitive_normals"].numpy().astype(np.float64)
        normals[miss] = 0.0
        return RayHits(pts, t, gid.astype(np.intp), normals)

    def distance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Unsigned distance from each point to the nearest surface.

        Parameters
        ----------
        points : (N, 3) or (3,) array_like
            World points (m); rows with a NaN are left out.

        Returns
        -------
        (N,) ndarray
            Metres; NaN for the NaN rows.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.full(len(p), np.nan)
        ok = np.isfinite(p).all(axis=1)
        if ok.any():
            d = self._scene.compute_distance(_tensor(p[ok].astype(np.float32)))
            out[ok] = d.numpy().astype(np.float64)
        return out

    def cast_all(
        self, origins: ArrayLike, directions: ArrayLike, *, max_hits: int = 16, merge: float = 0.005
    ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """Every surface crossing of each ray, nearest first.

        Crossings closer than ``merge`` (m) along a ray are one (coincident ribbons of a
        bundle); at most ``max_hits`` are kept per ray.

        Parameters
        ----------
        origins, directions
            As :meth:`cast`.
        max_hits : int
            Most crossings kept per ray.
        merge : float
            Crossings closer than this along a ray are one (m).

        Returns
        -------
        points : (N, max_hits, 3) ndarray
            NaN-padded hit points.
        surface : (N, max_hits) ndarray of int
            Mesh index of each hit, −1 for padding.
        """

        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(origins, dtype=np.float64).reshape(-1, 3), d.shape)
        n = len(d)
        points = np.full((n, max_hits, 3), np.nan)
        surface = np.full((n, max_hits), -1, dtype=np.intp)
        if n == 0:
            return points, surface
        rays = _tensor(np.hstack([o, d]).astype(np.float32))
        ans = self._scene.list_intersections(rays)
        ray = ans["ray_ids"].numpy().astype(np.int64)
        t = ans["t_hit"].numpy().astype(np.float64)
        gid = ans["geometry_ids"].numpy().astype(np.int64)
        keep = t > 0
        ray, t, gid = ray[keep], t[keep], gid[keep]
        order = np.lexsort((t, ray))
        ray, t, gid = ray[order], t[order], gid[order]
        # drop a crossing within `merge` of the previous kept one on the same ray
        new_ray = np.r_[True, ray[1:] != ray[:-1]]
        distinct = new_ray | np.r_[True, np.diff(t) > merge]
        ray, t, gid = ray[distinct], t[distinct], gid[distinct]
        first = np.r_[0, np.flatnonzero(np.diff(ray)) + 1]
        rank = np.arange(len(ray)) - np.repeat(first, np.diff(np.r_[first, len(ray)]))
        ok = rank < max_hits
        ray, t, gid, rank = ray[ok], t[ok], gid[ok], rank[ok]
        points[ray, rank] = o[ray] + d[ray] * t[:, None]
        surface[ray, rank] = gid
        return points, surface


def plane_mesh(
    point: ArrayLike, normal: ArrayLike, *, size: float = 20.0, name: str = "plane"
) -> Mesh:
    """A square of side ``size`` (m) centred at ``point``, facing ``normal`` (two triangles).

    Parameters
    ----------
    point : (3,) array_like
        Its centre (m).
    normal : (3,) array_like
        Its normal (any length but zero).
    size : float
        Side length (m).
    name : str
        The mesh's name.

    Returns
    -------
    Mesh

    Raises
    ------
    InvalidSurface
        A zero normal or a size that is not positive.
    """
    p = np.asarray(point, dtype=np.float64).reshape(3)
    n = _unit(normal, "plane normal")
    if not size > 0:
        raise InvalidSurface(f"plane size must be > 0, got {size}", field="surfaces")
    a = _perpendicular(n)
    b = np.cross(n, a)
    h = size / 2.0
    v = np.array([p - h * a - h * b, p + h * a - h * b, p + h * a + h * b, p - h * a + h * b])
    return Mesh(name, v, np.array([[0, 1, 2], [0, 2, 3]]))


def cylinder_mesh(
    point: ArrayLike,
    axis: ArrayLike,
    radius: float,
    *,
    extent: tuple[float, float] = (-3.0, 3.0),
    segments: int = 720,
    name: str = "cylinder",
) -> Mesh:
    """An open cylinder (no caps) about the line ``point + s·axis``, ``s`` in ``extent``.

    Parameters
    ----------
    point : (3,) array_like
        A point of the axis (m).
    axis : (3,) array_like
        The axis direction (any length but zero).
    radius : float
        Radius (m).
    extent : (float, float)
        Where along the axis it starts and stops (m from ``point``).
    segments : int
        Facets around the axis.
    name : str
        The mesh's name.

    Returns
    -------
    Mesh
        ``2 · segments`` vertices and triangles.

    Raises
    ------
    InvalidSurface
        A zero axis, a radius or extent that is not positive, fewer than 3 segments.
    """
    p = np.asarray(point, dtype=np.float64).reshape(3)
    ax = _unit(axis, "cylinder axis")
    if not radius > 0 or not extent[1] > extent[0] or segments < 3:
        raise InvalidSurface(
            f"cylinder needs radius > 0, extent low < high and ≥ 3 segments, got "
            f"{radius}, {extent}, {segments}",
            field="surfaces",
        )
    a = _perpendicular(ax)
    b = np.cross(ax, a)
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = radius * (np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b)
    low = p + extent[0] * ax + ring
    high = p + extent[1] * ax + ring
    v = np.vstack([low, high])
    i = np.arange(segments)
    j = (i + 1) % segments
    tri = np.vstack(
        [np.stack([i, j, i + segments], 1), np.stack([j, j + segments, i + segments], 1)]
    )
    return Mesh(name, v, tri)


def labd_cylinder(*, extent: tuple[float, float] = (-3.0, 3.0)) -> Mesh:
    """The data README's approximate LABD cabin (a stand-in, fitted to the design).

    Parameters
    ----------
    extent : (float, float)
        Where along the cabin axis (world y) it starts and stops (m).

    Returns
    -------
    Mesh
        The cylinder of :data:`LABD_CYLINDER`, named ``labd-cylinder``.
    """
    point, axis, radius = LABD_CYLINDER
    return cylinder_mesh(point, axis, radius, extent=extent, name="labd-cylinder")


def ribbon_mesh(
    polyline: ArrayLike,
    *,
    width: float = RIBBON_WIDTH,
    axis_point: ArrayLike = LABD_CYLINDER[0],
    axis: ArrayLike = LABD_CYLINDER[1],
    orientation: Orientation = "radial",
    name: str = "ribbon",
) -> Mesh:
    """A strip ``width`` wide swept along ``polyline`` (see the module notes).

    Parameters
    ----------
    polyline : (M, 3) array_like
        The designed centreline (m).
    width : float
        Strip width (m), centred on the polyline.
    axis_point, axis : (3,) array_like
        The cabin axis (a line): ``r`` points from the route to it.
    orientation : {"radial", "wall"}
        ``"radial"``: the strip lies in the plane of ``t`` and ``r``; ``"wall"``: in the
        plane of ``t`` and ``t × r`` (on the wall, facing the axis).
    name : str
        The mesh's name.

    Returns
    -------
    Mesh
        Two vertices per distinct polyline point, two triangles per segment.

    Raises
    ------
    InvalidSurface
        Fewer than two distinct points, a width that is not positive, an unknown orientation.
    """
    if orientation not in ("radial", "wall"):
        raise ValueError(f"orientation must be 'radial' or 'wall', got {orientation!r}")
    if not width > 0:
        raise InvalidSurface(f"ribbon width must be > 0, got {width}", field="surfaces")
    c = np.asarray(polyline, dtype=np.float64).reshape(-1, 3)
    keep = np.r_[True, np.linalg.norm(np.diff(c, axis=0), axis=1) > 1e-9]
    c = c[keep]
    if len(c) < 2:
        raise InvalidSurface(f"ribbon {name!r} needs two distinct points", field="surfaces")
    w = _cross_directions(c, np.asarray(axis_point, float), _unit(axis, "axis"), orientation)
    h = width / 2.0
    v = np.vstack([c - h * w, c + h * w])
    m = len(c)
    i = np.arange(m - 1)
    tri = np.vstack([np.stack([i, i + 1, i + m], 1), np.stack([i + 1, i + 1 + m, i + m], 1)])
    return Mesh(name, v, tri)


def ribbons(
    routes: Sequence[tuple[str, ArrayLike]],
    *,
    width: float = RIBBON_WIDTH,
    orientation: Orientation = "radial",
    axis_point: ArrayLike = LABD_CYLINDER[0],
    axis: ArrayLike = LABD_CYLINDER[1],
) -> list[Mesh]:
    """One :func:`ribbon_mesh` per designed route.

    Parameters
    ----------
    routes : sequence of (str, (M, 3) array_like)
        ``(id, centreline)`` of each route (m).
    width, orientation, axis_point, axis
        As :func:`ribbon_mesh`.

    Returns
    -------
    list of Mesh
        Named ``ribbon:{id}``, in the order of ``routes``.
    """
    return [
        ribbon_mesh(
            line,
            width=width,
            orientation=orientation,
            axis_point=axis_point,
            axis=axis,
            name=f"ribbon:{rid}",
        )
        for rid, line in routes
    ]


def read_mesh(source: str | os.PathLike[str], *, name: str | None = None) -> Mesh:
    """Load a triangle mesh file with open3d's tensor reader.

    Parameters
    ----------
    source : str or path-like
        The file; its suffix must be one of :data:`MESH_SUFFIXES`.
    name : str, optional
        The mesh's name (default: the file name).

    Returns
    -------
    Mesh

    Raises
    ------
    InvalidSurface
        Unknown suffix, unreadable file, or no triangles in it (open3d answers an empty
        mesh, not an error, for a file it cannot parse).
    """
    import open3d as o3d

    path = Path(source)
    label = name or path.name
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InvalidSurface(
            f"{label}: mesh files must be one of {', '.join(MESH_SUFFIXES)}", field="surfaces"
        )
    if not path.is_file():
        raise InvalidSurface(f"{label}: no such mesh file", field="surfaces")
    try:
        mesh = o3d.t.io.read_triangle_mesh(str(path), enable_post_processing=True)
    except Exception as exc:  # open3d raises RuntimeError with its own text
        raise InvalidSurface(f"{label}: cannot read the mesh ({exc})", field="surfaces") from None
    tri = mesh.triangle.indices.numpy() if "indices" in mesh.triangle else np.empty((0, 3))
    ver = mesh.vertex.positions.numpy() if "positions" in mesh.vertex else np.empty((0, 3))
    if len(tri) == 0 or len(ver) == 0:
        raise InvalidSurface(f"{label}: the file holds no triangles", field="surfaces")
    return Mesh(label, np.asarray(ver, np.float64), np.asarray(tri, np.int64))


# ---------------------------------------------------------------------------------------------


def _scene(meshes: Sequence[Mesh]) -> Any:
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        scene.add_triangles(
            _tensor(m.vertices.astype(np.float32)),
            _tensor(m.triangles.astype(np.uint32)),
        )
    return scene


def _tensor(array: NDArray[Any]) -> Any:
    """An open3d tensor of a NumPy array (its stubs do not take NumPy's types)."""
    import open3d as o3d

    return o3d.core.Tensor.from_numpy(np.ascontiguousarray(array))


def _unit(v: ArrayLike, what: str) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(a))
    if not np.isfinite(n) or n < 1e-12:
        raise InvalidSurface(
            f"{what} must be a non-zero vector, got {a.tolist()}", field="surfaces"
        )
    return a / n


def _perpendicular(n: NDArray[np.float64]) -> NDArray[np.float64]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(n, helper)
    return a / np.linalg.norm(a)


def _cross_directions(
    c: NDArray[np.float64],
    axis_point: NDArray[np.float64],
    axis: NDArray[np.float64],
    orientation: Orientation,
) -> NDArray[np.float64]:
    """Unit cross direction of the ribbon at each polyline point, without flips."""
    t = np.gradient(c, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    rel = c - axis_point
    foot = axis_point + np.outer(rel @ axis, axis)
    r = foot - c
    r /= np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-12)
    # where the route runs toward the axis, span{t, r} is undefined: use the axis instead
    along = np.abs(np.sum(t * r, axis=1)) > 0.95
    r[along] = axis
    # radial: the part of r across the route; wall: across the route and across r
    w = r - np.sum(r * t, axis=1, keepdims=True) * t if orientation == "radial" else np.cross(t, r)
    w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-12)
    for k in range(1, len(w)):  # keep one side: no half-turns between neighbours
        if np.dot(w[k], w[k - 1]) < 0:
            w[k] = -w[k]
    return w
