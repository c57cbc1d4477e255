"""Pinhole cameras and HoloLens/Unity poses (perception.scene.camera), and LABD's designed cables
projected into every LABD-Syn view (they must land on the cable masks)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.scene.camera import (
    GL_TO_CV,
    InvalidPose,
    PinholeCamera,
    check_pose,
    holo_camera,
    read_holo_pose,
)
from tests.conftest import require_data


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _camera(rng: np.random.Generator, *, reflect: bool = False) -> PinholeCamera:
    pose = np.eye(4)
    pose[:3, :3] = _rotation(rng) @ (np.diag([1.0, 1.0, -1.0]) if reflect else np.eye(3))
    pose[:3, 3] = rng.normal(size=3)
    k = np.array([[500.0, 0.0, 321.0], [0.0, 480.0, 239.0], [0.0, 0.0, 1.0]])
    return PinholeCamera(k, pose, 640, 480)


def holo_pose_text(camera_to_world_gl: np.ndarray, projection: np.ndarray) -> str:
    """A pose file as LABD writes it: row-major, tabs and newlines, with a BOM."""

    def fmt(m: np.ndarray) -> str:
        return "".join("\t".join(f"{x:.6f}" for x in row) + "\n" for row in m)

    return "\ufeff" + json.dumps(
        {"cameraToWorldMatrix": fmt(camera_to_world_gl), "projectionMatrix": fmt(projection)}
    )


@pytest.mark.parametrize("reflect", [False, True])
def test_rays_pass_through_the_points_they_project_from(reflect: bool) -> None:
    rng = np.random.default_rng(1)
    cam = _camera(rng, reflect=reflect)
    assert cam.reflected is reflect
    local = np.column_stack(
        [rng.uniform(-1, 1, 200), rng.uniform(-0.7, 0.7, 200), rng.uniform(1.0, 4.0, 200)]
    )
    world = local @ cam.pose[:3, :3].T + cam.pose[:3, 3]
    px, depth = cam.project(world)
    assert np.allclose(depth, local[:, 2])
    origin, d = cam.rays(px)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    # the point lies on its ray: distance from the ray ~ 0
    rel = world - origin
    off = rel - np.sum(rel * d, axis=1, keepdims=True) * d
    assert np.abs(off).max() < 1e-9
    assert np.all(np.sum(rel * d, axis=1) > 0)


def test_points_behind_the_camera_do_not_project() -> None:
    cam = _camera(np.random.default_rng(2))
    behind = cam.center - 2.0 * cam.forward
    px, depth = cam.project(behind[None])
    assert depth[0] < 0 and np.isnan(px).all() and not cam.sees(px).any()


def test_principal_point_ray_is_the_optical_axis() -> None:
    cam = _camera(np.random.default_rng(3))
    cx, cy = cam.K[0, 2], cam.K[1, 2]
    _, d = cam.rays([[cy - 0.5, cx - 0.5]])
    assert np.allclose(d[0], cam.forward)


@pytest.mark.parametrize(
    "bad",
    [
        np.diag([2.0, 1.0, 1.0, 1.0]),  # a scale
        np.array([[1, 0.3, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], float),  # shear
        np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.1, 0, 0, 1]], float),  # projective
        np.full((4, 4), np.nan),
        np.eye(3),
    ],
)
def test_non_rigid_poses_are_refused(bad: np.ndarray) -> None:
    with pytest.raises(InvalidPose):
        check_pose(bad)


def test_a_reflection_is_a_valid_pose() -> None:
    pose = np.diag([1.0, 1.0, -1.0, 1.0])
    assert np.linalg.det(check_pose(pose)[:3, :3]) == pytest.approx(-1.0)


def test_holo_pose_follows_the_readme_ray_rule() -> None:
    """d = ((x_n + P02)/P00, (y_n + P12)/P11, −1) in the OpenGL frame, rotated by C2W."""
    rng = np.random.default_rng(4)
    c2w = np.eye(4)
    c2w[:3, :3] = _rotation(rng) @ np.diag([1.0, 1.0, -1.0])  # Unity: determinant −1
    c2w[:3, 3] = rng.normal(size=3)
    proj = np.array(
        [[1.50796, 0, 0.01634, 0], [0, 2.68330, -0.05728, 0], [0, 0, -1, 0], [0, 0, -1, 0]]
    )
    w, h = 896, 504
    cam = read_holo_pose(holo_pose_text(c2w, proj), width=w, height=h, principal_point="file")
    rows, cols = rng.uniform(0, h, 50), rng.uniform(0, w, 50)
    u, v = cols + 0.5, rows + 0.5
    xn, yn = (u - w / 2) / (w / 2), -(v - h / 2) / (h / 2)
    d_gl = np.stack(
        [(xn + proj[0, 2]) / proj[0, 0], (yn + proj[1, 2]) / proj[1, 1], -np.ones(50)], 1
    )
    expected = d_gl @ c2w[:3, :3].T
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    origin, d = cam.rays(np.stack([rows, cols], 1))
    assert np.allclose(origin, c2w[:3, 3], atol=1e-6)
    assert np.allclose(d, expected, atol=1e-5)
    assert cam.K[0, 0] == pytest.approx(1.50796 * w / 2) and cam.reflected
    centred = holo_camera(c2w, proj, width=w, height=h, principal_point="center")
    assert (centred.K[0, 2], centred.K[1, 2]) == (w / 2, h / 2)
    assert np.allclose(centred.pose[:3, :3], c2w[:3, :3] @ GL_TO_CV)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("not json", "not JSON"),
        ('{"projectionMatrix": "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"}', "cameraToWorldMatrix"),
        ('{"cameraToWorldMatrix": "1 2 3", "projectionMatrix": "1"}', "16 numbers"),
        (
            '{"cameraToWorldMatrix": "2 0 0 0 0 2 0 0 0 0 2 0 0 0 0 1",'
            ' "projectionMatrix": "1 0 0 0 0 1 0 0 0 0 -1 0 0 0 -1 0"}',
            "not orthonormal",
        ),
    ],
)
def test_broken_pose_files_name_the_problem(text: str, needle: str) -> None:
    with pytest.raises(InvalidPose) as info:
        read_holo_pose(text.encode(), width=10, height=10, field="v1.pose")
    assert needle in str(info.value) and info.value.field.startswith("v1.pose")


# ---------------------------------------------------------------------------------------------
# LABD-Syn


@pytest.fixture(scope="module")
def labd(loom_data: Path) -> tuple[Path, list]:
    from perception.scene.design_routes import read_design_dir

    root = loom_data / "cvf-dlo" / "LABD_Syn"
    design = loom_data / "cvf-dlo" / "LABD_design_cables"
    require_data("LABD-Syn", root / "json", design)
    return root, read_design_dir(design)


def _dense(routes: list) -> np.ndarray:
    from perception.scene.path3d import resample

    return np.concatenate([resample(np.asarray(r.polyline), 0.005) for r in routes])


def _median_mask_distance(root: Path, points: np.ndarray, principal_point: str) -> list[float]:
    out = []
    for pose in sorted((root / "json").glob("*.json")):
        mask = cv2.imread(str(root / "masks" / f"{pose.stem}.png"), cv2.IMREAD_GRAYSCALE) > 127
        cam = read_holo_pose(
            pose.read_bytes(),
            width=mask.shape[1],
            height=mask.shape[0],
            principal_point=principal_point,  # type: ignore[arg-type]
        )
        px, _ = cam.project(points)
        seen = cam.sees(px)
        assert seen.sum() > 100, f"{pose.stem}: no designed cable in view"
        far = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
        rc = np.rint(px[seen]).astype(int).clip(0, [mask.shape[0] - 1, mask.shape[1] - 1])
        out.append(float(np.median(far[rc[:, 0], rc[:, 1]])))
    return out


def test_designed_cables_land_on_every_labd_syn_mask(labd: tuple[Path, list]) -> None:
    root, routes = labd
    centred = _median_mask_distance(root, _dense(routes), "center")
    assert len(centred) == 19
    assert max(centred) == 0.0  # every view: the median design point is on the mask
    offset = _median_mask_distance(root, _dense(routes), "file")
    assert np.median(offset) > 3.0  # the HoloLens offsets do not belong to the renders


def test_labd_fov_is_about_67_degrees(labd: tuple[Path, list]) -> None:
    root, _ = labd
    cam = read_holo_pose((root / "json" / "temp1.json").read_bytes(), width=896, height=504)
    assert math.degrees(cam.horizontal_fov) == pytest.approx(67.1, abs=0.5)
    assert cam.reflected
