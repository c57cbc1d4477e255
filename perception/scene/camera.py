"""Pose-aware pinhole cameras: pixel → world ray and world point → pixel ([CVF-DLO]_ §III-B).

A :class:`PinholeCamera` holds the intrinsics ``K`` and a 4 × 4 **camera-to-world** pose in
OpenCV's camera frame (x right, y down, looking along +z). Cross-view fusion needs two things
of it: the ray through each path pixel (to meet the cable-laying surfaces: §III-B's projection
lines "from the camera's optical center through the DLO points, based on camera pose") and the
projection of world points (to check poses against the design, and to triangulate without a
surface).

HoloLens / Unity pose files (LABD)
----------------------------------
``{"cameraToWorldMatrix": "...", "projectionMatrix": "..."}``, 16 numbers each, **row-major**,
separated by tabs and newlines, UTF-8 with a byte-order mark. The camera frame is OpenGL's
(x right, y up, looking along −z), and the rotation block of ``cameraToWorldMatrix`` has
determinant −1: Unity's world is left-handed, so the matrix is a rotation composed with a
reflection. That is a valid rigid pose *of that world* and is kept as it is; any other
non-rigid matrix (scale, shear, a bottom row other than ``0 0 0 1``) is refused.

With ``P`` the projection matrix, the data README's ray rule
``d = ((x_n + P02)/P00, (y_n + P12)/P11, −1)``, ``x_n = (u − W/2)/(W/2)``,
``y_n = −(v − H/2)/(H/2)`` is the pinhole model with ``fx = P00·W/2``, ``fy = P11·H/2``,
``cx = W/2·(1 − P02)``, ``cy = H/2·(1 + P12)`` in OpenCV's frame, which is OpenGL's turned
by ``diag(1, −1, −1)``. LABD-Syn's renders use a centred principal point
(``principal_point="center"``: ``P02 = P12 = 0``); the HoloLens offsets in the files belong
to the real device (``"file"``) and are about 9 px off on the renders.

Pixels are ``(row, col)`` as everywhere in Loom; pixel ``(r, c)`` is the square whose centre
is at ``u = c + 0.5``, ``v = r + 0.5`` in the continuous image plane whose corner is
``(0, 0)`` (the convention of the README's ``u − W/2``).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from schemas.errors import LoomError

__all__ = [
    "GL_TO_CV",
    "PRINCIPAL_POINTS",
    "InvalidPose",
    "PinholeCamera",
    "PrincipalPoint",
    "holo_camera",
    "read_holo_pose",
]

PrincipalPoint = Literal["file", "center"]
#: ``--principal-point`` choices.
PRINCIPAL_POINTS: Final = ("file", "center")
#: OpenGL camera frame (x right, y up, −z forward) → OpenCV's (x right, y down, +z forward).
GL_TO_CV: Final = np.diag([1.0, -1.0, -1.0])
GL_TO_CV.setflags(write=False)
#: How far from orthonormal a pose's rotation block may be (HoloLens files print 5 digits).
RIGID_TOL: Final = 1e-3


class InvalidPose(LoomError):
    """A camera pose or projection that is not a rigid transform / a usable pinhole."""

    status = 422
    title = "Invalid camera pose"


@dataclass(frozen=True, slots=True, eq=False)
class PinholeCamera:
    """A pinhole camera with a camera-to-world pose (OpenCV camera frame).

    Attributes
    ----------
    K : (3, 3) ndarray of float64
        Intrinsics ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in pixels, continuous image
        coordinates (a pixel's centre is at ``col + 0.5, row + 0.5``).
    pose : (4, 4) ndarray of float64
        Camera-to-world: world point = ``pose[:3, :3] @ p_cam + pose[:3, 3]``. The rotation
        block is orthonormal; its determinant may be −1 (a left-handed world such as Unity's).
    width, height : int
        Image size in pixels.

    Raises
    ------
    InvalidPose
        ``K`` is not an upper-triangular intrinsic matrix with positive focal lengths, the
        pose is not rigid (see :func:`check_pose`), or the size is not positive.
    """

    K: NDArray[np.float64]
    pose: NDArray[np.float64]
    width: int
    height: int

    def __post_init__(self) -> None:
        k = np.array(self.K, dtype=np.float64)
        if k.shape != (3, 3) or not np.all(np.isfinite(k)):
            raise InvalidPose(f"K must be a finite 3×3 matrix, got shape {k.shape}", field="K")
        if k[0, 0] <= 0 or k[1, 1] <= 0 or not np.allclose(k[2], (0, 0, 1)) or k[1, 0] != 0:
            raise InvalidPose(
                f"K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], fx, fy > 0; got {k.tolist()}",
                field="K",
            )
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise InvalidPose(
                f"image size must be positive, got {self.width}×{self.height}", field="size"
            )
        pose = check_pose(self.pose)
        k.setflags(write=False)
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def center(self) -> NDArray[np.float64]:
        """The optical centre in the world.

        Returns
        -------
        (3,) ndarray
            A copy of the pose's translation (m).
        """
        return self.pose[:3, 3].copy()

    @property
    def forward(self) -> NDArray[np.float64]:
        """Unit viewing direction (the optical axis) in the world.

        Returns
        -------
        (3,) ndarray
        """
        d = self.pose[:3, :3] @ np.array([0.0, 0.0, 1.0])
        return d / np.linalg.norm(d)

    @property
    def reflected(self) -> bool:
        """Whether the pose maps into a left-handed world (rotation determinant −1).

        Returns
        -------
        bool
        """
        return bool(np.linalg.det(self.pose[:3, :3]) < 0)

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view, from the principal point to both edges.

        Returns
        -------
        float
            Radians.

        Examples
        --------
        >>> import numpy as np
        >>> K = np.array([[160.0, 0, 160], [0, 160.0, 120], [0, 0, 1]])
        >>> round(math.degrees(PinholeCamera(K, np.eye(4), 320, 240).horizontal_fov), 1)
        90.0
        """
        fx, cx = self.K[0, 0], self.K[0, 2]
        return float(math.atan(cx / fx) + math.atan((self.width - cx) / fx))

    def rays(self, pixels: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World rays through pixel centres.

        Parameters
        ----------
        pixels : (N, 2) array_like
            ``(row, col)``; fractional values are points inside the pixel grid.

        Returns
        -------
        origin : (3,) ndarray
            The optical centre (shared by every ray).
        directions : (N, 3) ndarray
            Unit directions in the world.
        """
        px = _pixels(pixels)
        u = px[:, 1] + 0.5
        v = px[:, 0] + 0.5
        fx, s, cx = self.K[0]
        fy, cy = self.K[1, 1], self.K[1, 2]
        y = (v - cy) / fy
        x = (u - cx - s * y) / fx
        d_cam = np.stack([x, y, np.ones_like(x)], axis=1)
        d = d_cam @ self.pose[:3, :3].T
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return self.center, d

    def project(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World points → pixel ``(row, col)`` (continuous, pixel centres at integers).

        Parameters
        ----------
        points : (N, 3) or (3,) array_like
            World points (m).

        Returns
        -------
        pixels : (N, 2) ndarray
            ``(row, col)``; NaN for points behind the camera (depth ≤ 0).
        depth : (N,) ndarray
            Distance along the optical axis (metres; ≤ 0 behind the camera).
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = (pts - self.pose[:3, 3]) @ np.linalg.inv(self.pose[:3, :3]).T
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uvw = cam @ self.K.T
            u = uvw[:, 0] / z - 0.5
            v = uvw[:, 1] / z - 0.5
        out = np.stack([v, u], axis=1)
        out[z <= 0] = np.nan
        return out, z

    def sees(self, pixels: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Which projected pixels fall inside the image.

        Parameters
        ----------
        pixels : (N, 2) ndarray
            ``(row, col)``, as :meth:`project` gives them (NaN rows: behind the camera).

        Returns
        -------
        (N,) ndarray of bool
            Inside the image (NaN: no).
        """
        r, c = pixels[:, 0], pixels[:, 1]
        with np.errstate(invalid="ignore"):
            return (r >= -0.5) & (r < self.height - 0.5) & (c >= -0.5) & (c < self.width - 0.5)


def check_pose(pose: ArrayLike, *, field: str = "pose") -> NDArray[np.float64]:
    """A 4 × 4 rigid transform, or a rigid transform composed with one reflection.

    Parameters
    ----------
    pose : (4, 4) array_like
        The matrix to check.
    field : str
        Where it came from, for the error.

    Returns
    -------
    (4, 4) ndarray of float64
        A read-only copy, bottom row exactly ``0 0 0 1``.

    Raises
    ------
    InvalidPose
        Not 4 × 4 finite numbers, a bottom row other than ``0 0 0 1``, or a 3 × 3 block
        that is not orthonormal within :data:`RIGID_TOL` (scale, shear, projection). The
        message gives the singular values, which say what is wrong.
    """
    p = np.array(pose, dtype=np.float64)
    if p.shape != (4, 4) or not np.all(np.isfinite(p)):
        raise InvalidPose(f"a pose is a finite 4×4 matrix, got shape {p.shape}", field=field)
    if not np.allclose(p[3], (0, 0, 0, 1), atol=RIGID_TOL):
        raise InvalidPose(f"the bottom row must be 0 0 0 1, got {p[3].tolist()}", field=field)
    sv = np.linalg.svd(p[:3, :3], compute_uv=False)
    if np.max(np.abs(sv - 1.0)) > RIGID_TOL:
        raise InvalidPose(
            "the rotation block is not orthonormal (singular values "
            f"{', '.join(f'{x:.5f}' for x in sv)}): not a rigid transform",
            field=field,
        )
    p[3] = (0, 0, 0, 1)
    p.setflags(write=False)
    return p


def holo_camera(
    camera_to_world: ArrayLike,
    projection: ArrayLike,
    *,
    width: int,
    height: int,
    principal_point: PrincipalPoint = "file",
    field: str = "pose",
) -> PinholeCamera:
    """A :class:`PinholeCamera` from HoloLens / Unity matrices (OpenGL camera frame).

    Parameters
    ----------
    camera_to_world : (4, 4) array_like
        ``cameraToWorldMatrix``: OpenGL camera frame (−z forward, y up) → world.
    projection : (4, 4) array_like
        ``projectionMatrix``: ``P00``, ``P11`` give the focal lengths, ``P02``, ``P12`` the
        principal point offset (see the module notes).
    width, height : int
        Image size (not in the pose file).
    principal_point : {"file", "center"}
        Take ``P02``, ``P12`` from the file, or put the principal point at the image centre.
    field : str
        Where the matrices came from, for the errors.

    Returns
    -------
    PinholeCamera
        In OpenCV's camera frame (the OpenGL frame turned by :data:`GL_TO_CV`).

    Raises
    ------
    InvalidPose
        A non-rigid pose, or a projection without positive focal terms.
    ValueError
        An unknown ``principal_point``.
    """
    if principal_point not in PRINCIPAL_POINTS:
        raise ValueError(f"principal_point must be 'file' or 'center', got {principal_point!r}")
    c2w = check_pose(camera_to_world, field=f"{field}.cameraToWorldMatrix")
    p = np.array(projection, dtype=np.float64)
    if p.shape != (4, 4) or not np.all(np.isfinite(p)) or p[0, 0] <= 0 or p[1, 1] <= 0:
        raise InvalidPose(
            "projectionMatrix must be a finite 4×4 matrix with P00, P11 > 0",
            field=f"{field}.projectionMatrix",
        )
    p02, p12 = (p[0, 2], p[1, 2]) if principal_point == "file" else (0.0, 0.0)
    half_w, half_h = width / 2.0, height / 2.0
    k = np.array(
        [
            [p[0, 0] * half_w, 0.0, half_w * (1.0 - p02)],
            [0.0, p[1, 1] * half_h, half_h * (1.0 + p12)],
            [0.0, 0.0, 1.0],
        ]
    )
    pose = np.eye(4)
    pose[:3, :3] = c2w[:3, :3] @ GL_TO_CV
    pose[:3, 3] = c2w[:3, 3]
    return PinholeCamera(k, pose, int(width), int(height))


def read_holo_pose(
    source: str | bytes,
    *,
    width: int,
    height: int,
    principal_point: PrincipalPoint = "file",
    field: str = "pose",
) -> PinholeCamera:
    """Parse a LABD / HoloLens pose file (JSON text or bytes, BOM allowed).

    Parameters
    ----------
    source : str or bytes
        The file's content: ``cameraToWorldMatrix`` and ``projectionMatrix``, 16 numbers
        each, row-major (see the module notes).
    width, height : int
        Image size in pixels (not in the file).
    principal_point : {"file", "center"}
        As :func:`holo_camera`.
    field : str
        Where the file came from, for the errors.

    Returns
    -------
    PinholeCamera

    Raises
    ------
    InvalidPose
        Not JSON, a matrix key missing, not 16 numbers, or a non-rigid pose.
    """
    text = source.decode("utf-8-sig", errors="replace") if isinstance(source, bytes) else source
    text = text.lstrip("\ufeff")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidPose(f"pose file is not JSON: {exc.msg} at {exc.pos}", field=field) from None
    if not isinstance(doc, dict):
        raise InvalidPose("pose file must be a JSON object", field=field)
    mats = [_matrix(doc, key, field) for key in ("cameraToWorldMatrix", "projectionMatrix")]
    return holo_camera(
        mats[0],
        mats[1],
        width=width,
        height=height,
        principal_point=principal_point,
        field=field,
    )


def _matrix(doc: dict[str, object], key: str, field: str) -> NDArray[np.float64]:
    raw = doc.get(key)
    if raw is None:
        raise InvalidPose(f"pose file has no {key!r}", field=f"{field}.{key}")
    try:
        values = [float(x) for x in raw.split()] if isinstance(raw, str) else list(map(float, raw))  # type: ignore[call-overload]
    except (TypeError, ValueError):
        raise InvalidPose(f"{key} must hold 16 numbers", field=f"{field}.{key}") from None
    if len(values) != 16:
        raise InvalidPose(f"{key} must hold 16 numbers, got {len(values)}", field=f"{field}.{key}")
    return np.array(values, dtype=np.float64).reshape(4, 4)  # row-major, as written


def _pixels(pixels: ArrayLike) -> NDArray[np.float64]:
    px = np.asarray(pixels, dtype=np.float64)
    if px.ndim != 2 or px.shape[1] != 2:
        px = px.reshape(-1, 2)
    return px
