"""Cable-laying surfaces and ray casting (perception.scene.surfaces), and the LABD tube-mesh reader
that gives the designed centrelines (perception.scene.design_routes)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from perception.scene.design_routes import InvalidDesignRoute, read_labd_cable, tube_centreline
from perception.scene.surfaces import (
    LABD_CYLINDER,
    InvalidSurface,
    Mesh,
    Surfaces,
    cylinder_mesh,
    labd_cylinder,
    plane_mesh,
    read_mesh,
    ribbon_mesh,
)
from tests.conftest import require_data


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_plane_hits_where_the_ray_meets_it_and_misses_are_marked() -> None:
    scene = Surfaces((plane_mesh((0, 0, 2), (0, 0, -1), size=4.0),))
    rng = np.random.default_rng(0)
    d = _unit(
        np.column_stack([rng.uniform(-0.5, 0.5, 50), rng.uniform(-0.5, 0.5, 50), np.ones(50)])
    )
    hits = scene.cast(np.zeros(3), d)
    assert hits.hit.all()
    expected = d * (2.0 / d[:, 2:3])
    assert np.allclose(hits.points, expected, atol=1e-5)
    assert np.allclose(np.abs(hits.normals[:, 2]), 1.0)
    away = scene.cast(np.zeros(3), [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    assert not away.hit.any() and np.isnan(away.points).all() and (away.surface == -1).all()


def test_cylinder_seen_from_inside_hits_at_its_radius() -> None:
    point, axis, radius = LABD_CYLINDER
    scene = Surfaces((labd_cylinder(),))
    rng = np.random.default_rng(1)
    origin = np.array(point) + np.array([0.2, -0.3, 0.1])
    azimuth, elevation = rng.uniform(0, 2 * np.pi, 300), rng.uniform(-0.7, 0.7, 300)
    d = np.column_stack(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.sin(elevation),
            np.cos(elevation) * np.sin(azimuth),
        ]
    )
    hits = scene.cast(origin, d)
    assert hits.hit.all()
    rel = hits.points - np.array(point)
    r = np.linalg.norm(rel - np.outer(rel @ np.array(axis), axis), axis=1)
    # the chord error of 720 facets at r = 1.211 m is 0.012 mm
    assert np.abs(r - radius).max() < 2e-5
    assert np.all(hits.distance > 0)


def test_cast_all_lists_every_crossing_nearest_first() -> None:
    scene = Surfaces(
        (plane_mesh((0, 0, 1), (0, 0, 1)), plane_mesh((0, 0, 3), (0, 0, 1))), opaque=False
    )
    points, surface = scene.cast_all(np.zeros(3), [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    assert np.allclose(points[0, :2, 2], [1.0, 3.0]) and list(surface[0, :2]) == [0, 1]
    assert np.isnan(points[1]).all() and (surface[1] == -1).all()
    first = scene.cast(np.zeros(3), [[0.0, 0.0, 1.0]])
    assert first.points[0, 2] == pytest.approx(1.0)


@pytest.mark.parametrize("orientation", ["wall", "radial"])
def test_ribbon_is_60_mm_wide_along_the_route_and_oriented(orientation: str) -> None:
    # a horizontal arc on the cabin wall
    point, _, radius = LABD_CYLINDER
    phi = np.linspace(0.0, 1.0, 60)
    route = np.column_stack(
        [point[0] + radius * np.cos(phi), np.full(60, -0.2), point[2] + radius * np.sin(phi)]
    )
    mesh = ribbon_mesh(route, orientation=orientation)  # type: ignore[arg-type]
    m = len(route)
    width = np.linalg.norm(mesh.vertices[m:] - mesh.vertices[:m], axis=1)
    assert np.allclose(width, 0.060)
    assert np.allclose(0.5 * (mesh.vertices[m:] + mesh.vertices[:m]), route)
    tri = mesh.vertices[mesh.triangles]
    normal = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    mid = tri.mean(axis=1)
    radial = _unit(
        np.column_stack([mid[:, 0] - point[0], np.zeros(len(mid)), mid[:, 2] - point[2]])
    )
    along = np.abs(np.sum(normal * radial, axis=1))
    if orientation == "wall":  # lies on the wall: faces the axis
        assert along.min() > 0.99
    else:  # stands on the wall: contains the direction to the axis
        assert along.max() < 0.01


def test_ribbon_catches_rays_through_its_route_from_a_camera() -> None:
    route = np.column_stack([np.linspace(-0.5, 0.5, 40), np.zeros(40), np.full(40, 1.2)])
    scene = Surfaces(
        (ribbon_mesh(route, axis_point=(0, 0, 0), axis=(0, 1, 0), orientation="wall"),),
        opaque=False,
    )
    origin = np.array([0.1, 0.3, 0.0])
    hits = scene.cast(origin, _unit(route - origin))
    assert hits.hit.all() and np.abs(hits.points - route).max() < 1e-5


def test_mesh_files_load_and_broken_ones_are_named(tmp_path: Path) -> None:
    obj = tmp_path / "wall.obj"
    obj.write_text("v 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\nf 1 2 3\nf 2 4 3\n")
    mesh = read_mesh(obj)
    assert len(mesh.triangles) == 2 and mesh.name == "wall.obj"
    hit = Surfaces((mesh,)).cast(np.zeros(3), [[0.25, 0.25, 1.0]])
    assert hit.hit[0] and hit.points[0, 2] == pytest.approx(1.0)
    broken = tmp_path / "broken.ply"
    broken.write_bytes(b"ply\nthis is not a mesh\n")
    with pytest.raises(InvalidSurface, match=r"broken\.ply"):
        read_mesh(broken)
    with pytest.raises(InvalidSurface, match="must be one of"):
        read_mesh(tmp_path / "wall.txt")
    with pytest.raises(InvalidSurface, match="no such"):
        read_mesh(tmp_path / "absent.stl")


def test_degenerate_surfaces_are_refused() -> None:
    with pytest.raises(InvalidSurface):
        Surfaces(())
    with pytest.raises(InvalidSurface):
        Mesh("empty", np.zeros((3, 3)), np.empty((0, 3), int))
    with pytest.raises(InvalidSurface):
        Mesh("bad index", np.zeros((3, 3)), np.array([[0, 1, 5]]))
    with pytest.raises(InvalidSurface):
        plane_mesh((0, 0, 0), (0, 0, 0))
    with pytest.raises(InvalidSurface):
        cylinder_mesh((0, 0, 0), (0, 1, 0), -1.0)
    with pytest.raises(InvalidSurface):
        ribbon_mesh([[0, 0, 0], [0, 0, 0]])


# ---------------------------------------------------------------------------------------------
# designed centrelines from tube meshes


def _tube(axis: np.ndarray, radius: float = 0.003, sides: int = 8) -> np.ndarray:
    t = np.gradient(axis, axis=0)
    t = _unit(t)
    a = _unit(np.cross(t, [0.0, 0.0, 1.0]))
    b = np.cross(t, a)
    phi = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    rings = axis[:, None, :] + radius * (
        np.cos(phi)[None, :, None] * a[:, None, :] + np.sin(phi)[None, :, None] * b[:, None, :]
    )
    return rings.reshape(-1, 3)


def test_tube_centreline_recovers_the_axis_in_order() -> None:
    s = np.linspace(0.0, 1.0, 150)
    axis = np.column_stack([np.cos(2 * s), 0.3 * s, np.sin(2 * s)])  # a rising arc, 2.1 m
    verts = _tube(axis)
    rng = np.random.default_rng(3)
    shuffled = np.vstack([verts, verts[:200]])[rng.permutation(len(verts) + 200)]
    line = tube_centreline(shuffled, start=axis[0], stop=axis[-1])
    from scipy.spatial import cKDTree

    assert cKDTree(axis).query(line)[0].max() < 0.0015
    assert np.linalg.norm(line[0] - axis[0]) < 0.003 and np.linalg.norm(line[-1] - axis[-1]) < 0.003
    # ordered: arc length of the centreline ≈ that of the axis
    length = np.linalg.norm(np.diff(line, axis=0), axis=1).sum()
    true = np.linalg.norm(np.diff(axis, axis=0), axis=1).sum()
    assert length == pytest.approx(true, rel=0.03)


def test_labd_cable_file_reader(tmp_path: Path) -> None:
    s = np.linspace(0.0, 1.0, 80)
    axis = np.column_stack([s, np.zeros(80), np.zeros(80)])
    doc = {"Terminal_1": [1.0, 0, 0], "Terminal_2": [0.0, 0, 0], "Cable": _tube(axis).tolist()}
    path = tmp_path / "W09_1.json"
    path.write_text("\ufeff" + json.dumps(doc), encoding="utf-8")
    route = read_labd_cable(path)
    assert route.id == "W09_1" and len(route.terminals) == 2
    line = np.asarray(route.polyline)
    assert line[0, 0] > 0.99 and line[-1, 0] < 0.01  # Terminal_1 → Terminal_2
    (tmp_path / "W09_2.json").write_text('{"Terminal_1": [0, 0, 0]}')
    with pytest.raises(InvalidDesignRoute, match="Cable"):
        read_labd_cable(tmp_path / "W09_2.json")
    with pytest.raises(InvalidDesignRoute):
        read_labd_cable(b"not json")


def test_labd_design_cables(loom_data: Path) -> None:
    from perception.scene.design_routes import read_design_dir

    folder = require_data("LABD-Syn", loom_data / "cvf-dlo" / "LABD_design_cables")
    routes = read_design_dir(folder)
    assert len(routes) == 14
    for r in routes:
        line = np.asarray(r.polyline)
        length = np.linalg.norm(np.diff(line, axis=0), axis=1).sum()
        assert 2.0 < length < 7.0, r.id  # "2 to 7 m" (the paper)
        assert np.linalg.norm(line[0] - r.terminals[0]) < 0.005
        assert np.linalg.norm(line[-1] - r.terminals[1]) < 0.005


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".stl", ".off", ".gltf"])
def test_mesh_formats_open3d_writes_are_read_back(tmp_path: Path, suffix: str) -> None:
    import open3d as o3d

    box = o3d.geometry.TriangleMesh.create_box(1.0, 1.0, 1.0)
    box.compute_triangle_normals()
    box.compute_vertex_normals()
    path = tmp_path / f"box{suffix}"
    assert o3d.io.write_triangle_mesh(str(path), box)
    mesh = read_mesh(path)
    assert len(mesh.triangles) == 12
    hit = Surfaces((mesh,)).cast([0.5, 0.5, -1.0], [[0.0, 0.0, 1.0]])
    assert hit.hit[0] and hit.points[0, 2] == pytest.approx(0.0, abs=1e-6)


def test_distance_to_the_surfaces_is_unsigned_and_keeps_nan() -> None:
    wall = Surfaces((plane_mesh((0, 0, 1.0), (0, 0, -1), size=4.0),))
    d = wall.distance([[0.1, 0.2, 0.94], [0.0, 0.0, 1.05], [np.nan, 0.0, 0.0]])
    assert np.allclose(d[:2], [0.06, 0.05], atol=1e-5) and np.isnan(d[2])
