"""Many views → scene route network → designed cables identified (perception.scene).

A synthetic scene stands in for a cabin: a Y harness (two cables sharing a trunk) laid on a
flat wall 1 m in front of two cameras that each see a part of it, junction included. The
views are rendered by projecting the designed cables, so the design is the ground truth.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.dlo.pairing import Pairing
from perception.scene import (
    SceneView,
    build_network,
    extract_view,
    failed_view,
    identify,
    run_scene,
    to_schema,
)
from perception.scene.camera import GL_TO_CV, PinholeCamera
from perception.scene.carry import scene_pairs
from perception.scene.path3d import resample
from perception.scene.surfaces import Surfaces, plane_mesh
from schemas.errors import LoomError
from schemas.scene import DesignedRoute, SceneResult
from tests.conftest import require_data

W, H, F = 320, 240, 400.0
WALL_Z = 1.0


def _bezier(a: list[float], b: list[float], c: list[float], n: int = 200) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - t) ** 2 * np.array(a) + 2 * (1 - t) * t * np.array(b) + t**2 * np.array(c)


def y_harness() -> list[DesignedRoute]:
    """Two cables on the wall z = 1: a shared trunk, then an upper and a lower branch."""
    trunk = _bezier([-0.45, 0.05, WALL_Z], [-0.2, -0.03, WALL_Z], [0.0, 0.0, WALL_Z])
    upper = _bezier([0.0, 0.0, WALL_Z], [0.15, 0.0, WALL_Z], [0.40, 0.13, WALL_Z])
    lower = _bezier([0.0, 0.0, WALL_Z], [0.15, 0.0, WALL_Z], [0.40, -0.12, WALL_Z])
    out = []
    for name, branch in (("A", upper), ("B", lower)):
        line = np.vstack([trunk, branch[1:]])
        out.append(
            DesignedRoute(
                id=name, polyline=line.tolist(), terminals=[line[0].tolist(), line[-1].tolist()]
            )
        )
    return out


def camera(x: float, y: float = 0.0, *, yaw_deg: float = 0.0, z: float = 0.0) -> PinholeCamera:
    """A camera at (x, y, z) looking along +z (turned by ``yaw`` about the vertical)."""
    yaw = np.radians(yaw_deg)
    rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = (x, y, z)
    k = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1]])
    return PinholeCamera(k, pose, W, H)


def render(cam: PinholeCamera, routes: list[DesignedRoute]) -> tuple[np.ndarray, np.ndarray]:
    """Image (BGR) and mask of the designed cables as ``cam`` sees them (5 px wide)."""
    image = np.full((H, W, 3), 70, np.uint8)
    mask = np.zeros((H, W), np.uint8)
    for r in routes:
        px, depth = cam.project(resample(np.asarray(r.polyline), 0.002))
        ok = depth > 0
        pts = np.round(px[ok][:, ::-1] * 8).astype(np.int32)  # (x, y), 3 fractional bits
        cv2.polylines(mask, [pts], False, 255, 5, cv2.LINE_8, 3)
    image[mask > 0] = (30, 30, 200)
    return image, mask > 0


def pose_file(cam: PinholeCamera) -> bytes:
    """The camera as a HoloLens/Unity pose file (OpenGL frame, row-major, BOM)."""
    c2w = np.eye(4)
    c2w[:3, :3] = cam.pose[:3, :3] @ GL_TO_CV
    c2w[:3, 3] = cam.pose[:3, 3]
    proj = np.zeros((4, 4))
    proj[0, 0], proj[1, 1] = 2 * cam.K[0, 0] / cam.width, 2 * cam.K[1, 1] / cam.height
    proj[0, 2] = 1 - 2 * cam.K[0, 2] / cam.width
    proj[1, 2] = 2 * cam.K[1, 2] / cam.height - 1
    proj[2, 2] = proj[3, 2] = -1.0

    def fmt(m: np.ndarray) -> str:
        return "".join("\t".join(f"{x:.6f}" for x in row) + "\n" for row in m)

    doc = {"cameraToWorldMatrix": fmt(c2w), "projectionMatrix": fmt(proj)}
    return ("\ufeff" + json.dumps(doc)).encode("utf-8")


def scene_views(routes: list[DesignedRoute]) -> list[SceneView]:
    out = []
    for name, cam in (("left", camera(-0.22)), ("right", camera(0.22))):
        image, mask = render(cam, routes)
        out.append(SceneView(name, image, mask, cam))
    return out


def wall() -> Surfaces:
    return Surfaces((plane_mesh((0, 0, WALL_Z), (0, 0, -1), size=4.0),), label="wall")


# ---------------------------------------------------------------------------------------------


def test_two_views_of_a_y_harness_give_both_cables() -> None:
    routes = y_harness()
    views = scene_views(routes)
    assert all(v.mask[:, 0].any() or v.mask[:, -1].any() for v in views)  # each sees a part
    net, found = run_scene(views, wall(), designed=routes, refine=False)
    assert found is not None
    assert {c.cable for c in found if c.identified} == {"A", "B"}
    assert len({c.route for c in found}) == 2  # one route each
    for c in found:
        assert c.error is not None and np.median(c.error) < 0.003 and c.coverage > 0.95
        assert max(c.terminal_distance) < 0.02
        assert not c.excursions
    # the trunk seen by both views is one merged path3D
    assert any(set(p.views) == {"left", "right"} for p in net.paths)
    # candidates are built from the images: each lies on the wall
    for r in net.routes:
        assert np.abs(r.polyline[:, 2] - WALL_Z).max() < 1e-4


def test_network_and_identification_as_schemas() -> None:
    routes = y_harness()
    net, found = run_scene(scene_views(routes), wall(), designed=routes)
    result = to_schema(net, found, surface="wall")
    again = SceneResult.model_validate_json(result.model_dump_json())
    assert again.cables_identified == 2 and again.cables_designed == 2
    network = again.network
    assert len(network.routes) == len(net.routes) and network.surface == "wall"
    ids = {e.id for e in network.ends}
    assert all(p.a in ids and p.b in ids for p in network.end_pairs)
    for path in network.path3ds:
        assert path.spline.degree in (1, 3)
        assert len(path.spline.knots) == len(path.spline.control_points) + path.spline.degree + 1
    assert all(v.problem is None for v in network.views)
    dev = again.identification[0].deviation
    assert dev is not None and len(dev.s) == len(dev.distance) and dev.excursions == []


def test_a_moved_cable_shows_as_an_excursion() -> None:
    routes = y_harness()
    # the real cable B hangs 40 mm lower at its branch than designed
    line = np.asarray(routes[1].polyline).copy()
    far = line[:, 0] > 0.2
    line[far, 1] -= 0.04 * (line[far, 0] - 0.2) / 0.2
    laid = [routes[0], DesignedRoute(id="B", polyline=line.tolist(), terminals=routes[1].terminals)]
    _, found = run_scene(scene_views(laid), wall(), designed=routes)
    (b,) = [c for c in found if c.cable == "B"]
    assert b.excursions and b.excursions[-1][2] == pytest.approx(0.04, abs=0.01)
    # the excursion is at the branch end (arc length near the end of the design)
    design_length = np.linalg.norm(np.diff(np.asarray(routes[1].polyline), axis=0), axis=1).sum()
    assert b.excursions[-1][1] > design_length - 0.05


def test_bad_views_are_reported_and_the_rest_is_processed() -> None:
    routes = y_harness()
    views: list = scene_views(routes)
    image, mask = render(camera(0.0), routes)
    away = camera(0.0, yaw_deg=180.0)  # looks away from the wall: every ray misses
    views.append(SceneView("away", image, mask, away))
    views.append(failed_view("broken", "pose: not a rigid transform"))
    empty = SceneView("empty", image, np.zeros_like(mask), camera(0.0))
    views.append(empty)
    side_image, side_mask = render(camera(1.3, z=0.45, yaw_deg=-62.0), routes)
    views.append(SceneView("side", side_image, side_mask, camera(1.3, z=0.45, yaw_deg=-62.0)))
    net, found = run_scene(views, wall(), designed=routes)
    report = {v.name: v.problem for v in to_schema(net, found, surface="wall").network.views}
    assert "laying surface" in report["away"]
    assert report["broken"] == "pose: not a rigid transform"
    assert "empty mask" in report["empty"]
    assert "no overlap" in report["side"]  # turned beyond the field of view of the others
    assert report["left"] is None and report["right"] is None
    assert {c.cable for c in found if c.identified} == {"A", "B"}


def test_no_usable_view_is_an_error() -> None:
    from perception.scene import SceneError

    with pytest.raises(SceneError, match="broken"):
        build_network([failed_view("broken", "unreadable image")])


def test_scene_pairs_let_a_trunk_reach_every_branch() -> None:
    """LABD temp16: a trunk (end 3) and three branches; Fig. 3's rule pairs two branches."""
    from perception.dlo.skeleton import PathEnd

    ends = tuple(PathEnd(k, 1, (0, k), 0) for k in range(4))
    costs = np.array(
        [
            [np.inf, 1.98, 1.48, 0.84],
            [1.98, np.inf, 1.63, 0.01],
            [1.48, 1.63, np.inf, 0.73],
            [0.84, 0.01, 0.73, np.inf],
        ]
    )
    from perception.dlo.pairing import EndPair

    greedy = (
        EndPair(ends[1], ends[3], 0.01, 0, 0, 0, 0),
        EndPair(ends[0], ends[2], 1.48, 0, 0, 0, 0),
    )
    pairs = {(i, j) for i, j, _ in scene_pairs(Pairing(0, ends, greedy, (), costs))}
    assert {(1, 3), (0, 2), (0, 3), (2, 3)} == pairs
    # below the ceiling nothing is added
    cheap = (
        EndPair(ends[1], ends[3], 0.01, 0, 0, 0, 0),
        EndPair(ends[0], ends[2], 0.5, 0, 0, 0, 0),
    )
    assert {(i, j) for i, j, _ in scene_pairs(Pairing(0, ends, cheap, (), costs))} == {
        (1, 3),
        (0, 2),
    }


def test_triangulation_without_a_surface() -> None:
    routes = y_harness()
    views = scene_views(routes)
    # views from higher and lower: the horizontal trunk lies along the epipolar lines of
    # two views side by side, so it needs a vertical baseline
    for name, cam in (("high", camera(0.15, 0.25)), ("low", camera(-0.15, -0.25))):
        image, mask = render(cam, routes)
        views.append(SceneView(name, image, mask, cam))
    net, found = run_scene(views, None, designed=routes)
    assert found is not None
    points = np.vstack([p.curve.samples for p in net.paths])
    from scipy.spatial import cKDTree

    design = np.vstack([resample(np.asarray(r.polyline), 0.001) for r in routes])
    assert np.median(cKDTree(design).query(points)[0]) < 0.005
    assert {c.cable for c in found if c.identified} == {"A", "B"}


def four_views(routes: list[DesignedRoute]) -> list[SceneView]:
    """Side by side and above/below (a vertical baseline for the horizontal trunk)."""
    views = scene_views(routes)
    for name, cam in (("high", camera(0.15, 0.25)), ("low", camera(-0.15, -0.25))):
        image, mask = render(cam, routes)
        views.append(SceneView(name, image, mask, cam))
    return views


def test_triangulation_refines_cables_standing_off_the_surface() -> None:
    """The harness hangs 60 mm in front of the wall: projected onto the wall alone every
    point lands up to 60 mm behind the cable, and neither cable is covered within 30 mm;
    refined by triangulation the routes come back onto the cables."""
    standoff = 0.06
    routes = [
        DesignedRoute(
            id=r.id,
            polyline=(np.asarray(r.polyline) - [0, 0, standoff]).tolist(),
            terminals=(np.asarray(r.terminals) - [0, 0, standoff]).tolist(),
        )
        for r in y_harness()
    ]
    views = four_views(routes)
    _, flat = run_scene(views, wall(), designed=routes, refine=False)
    assert flat is not None and not any(c.identified for c in flat)
    net, found = run_scene(views, wall(), designed=routes)
    assert found is not None
    assert {c.cable for c in found if c.identified} == {"A", "B"}
    for c in found:
        assert c.error is not None and np.median(c.error) < 0.005
    # the network is still the wall's: every path3D is made of the views' surface hits,
    # and the refined points lie on the rays in front of it
    for p in net.paths:
        assert np.abs(p.points[:, 2] - WALL_Z).max() < 1e-4
        assert p.refined is not None and np.median(p.refined[:, 2]) < WALL_Z - 0.03


def test_cables_on_the_surface_stay_identified_when_refined() -> None:
    """On the wall itself refinement costs a little accuracy (median 0 → ~3.5 mm, and one
    wrong two-view match held to a branch end: docs/SCENES.md) but loses no cable."""
    routes = y_harness()
    _, found = run_scene(four_views(routes), wall(), designed=routes)
    assert found is not None and {c.cable for c in found if c.identified} == {"A", "B"}
    for c in found:
        assert c.error is not None and np.median(c.error) < 0.005


def test_extract_view_checks_sizes() -> None:
    routes = y_harness()
    cam = camera(0.0)
    image, mask = render(cam, routes)
    small = np.zeros((10, 10), bool)
    assert "differ" in extract_view("v", image, small, cam, wall()).problem
    identify_none = identify(build_network([extract_view("v", image, mask, cam, wall())]), [])
    assert identify_none == []


@pytest.fixture(scope="module")
def labd_net(loom_data: Path):
    from perception.scene.design_routes import read_design_dir
    from service.cli.eval.scene import load_surfaces, read_labd_views

    root = loom_data / "cvf-dlo" / "LABD_Syn"
    design = loom_data / "cvf-dlo" / "LABD_design_cables"
    require_data("LABD-Syn", root, design)
    designed = read_design_dir(design)
    views = read_labd_views(root)
    return designed, run_scene(views, load_surfaces("ribbon", designed=designed), designed=designed)


def test_labd_routes_come_from_the_images(labd_net) -> None:
    _, (net, found) = labd_net
    assert sum(c.identified for c in found) == 14
    # every path3D is made of views' paths, and every candidate of path3Ds
    assert all(p.views for p in net.paths)
    ids = {p.id for p in net.paths}
    assert all(set(r.paths) <= ids for r in net.routes)
    # W01_1's route starts at the branch terminal and follows the shared trunk
    w01 = next(c for c in found if c.cable == "W01_1")
    assert w01.coverage > 0.9 and min(w01.terminal_distance) < 0.02


def test_a_route_search_past_its_limit_falls_back_to_greedy_routes() -> None:
    routes = y_harness()
    results = [extract_view(v.name, v.image, v.mask, v.camera, wall()) for v in scene_views(routes)]
    full = build_network(results)
    capped = build_network(results, limit=1)
    assert not full.truncated and capped.truncated
    assert 1 <= len(capped.routes) <= len(full.free)
    ends = {tuple(sorted(r.ends)) for r in full.routes}
    assert all(tuple(sorted(r.ends)) in ends for r in capped.routes)


def test_a_junction_seen_across_splits_the_merged_path3d() -> None:
    """A third view sees trunk and upper branch as one unbroken cable (the lower branch is
    hidden there): merged, that stretch runs across the junction, and the other views' End
    Pairs into the lower branch must still reach the trunk."""
    routes = y_harness()
    views = scene_views(routes)
    cam = camera(0.0, z=-0.4)  # farther back: sees the whole harness
    image, mask = render(cam, routes[:1])  # cable A only: B's branch hidden
    views.append(SceneView("across", image, mask, cam))
    net, found = run_scene(views, wall(), designed=routes)
    assert found is not None and {c.cable for c in found if c.identified} == {"A", "B"}
    split = [p for p in net.paths if "across" in p.views and "." in p.id]
    assert split, "the stretch across the junction was not split"


def test_pose_noise_turns_and_moves_every_camera_by_the_amount_asked() -> None:
    from service.cli.eval.scene import perturb_poses

    views: list = [*scene_views(y_harness()), failed_view("broken", "no pose file")]
    moved = perturb_poses(views, 0.5, 0.005, seed=0)
    assert moved[-1] is views[-1]  # a failed view is left as it is
    for before, after in zip(views[:-1], moved[:-1], strict=True):
        shift = np.linalg.norm(after.camera.center - before.camera.center)
        turn = after.camera.pose[:3, :3] @ before.camera.pose[:3, :3].T
        angle = np.degrees(np.arccos(np.clip((np.trace(turn) - 1) / 2, -1, 1)))
        assert shift == pytest.approx(0.005, abs=1e-9) and angle == pytest.approx(0.5, abs=1e-6)
        assert after.mask is before.mask and np.array_equal(after.camera.K, before.camera.K)
    again = perturb_poses(views, 0.5, 0.005, seed=0)
    other = perturb_poses(views, 0.5, 0.005, seed=1)
    assert np.array_equal(again[0].camera.pose, moved[0].camera.pose)
    assert not np.allclose(other[0].camera.pose, moved[0].camera.pose)
    with pytest.raises(LoomError):
        perturb_poses(views, -0.5, 0.005, seed=0)
