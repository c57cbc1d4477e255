"""The station of a synthetic scene: a rectified stereo camera above a tilted work surface.

Every step of the synthesizer works in one of three frames, and these two classes convert
between them: the camera frame (OpenCV: x right, y down, z forward, metres), pixels ``[u, v]``,
and plane coordinates ``(a, b)`` on the work surface (metres), where the layout is drawn. The
camera is the station of [Topo23]_ §III (1216×1024 px, fx ≈ 1400 px, baseline 0.25 m); its
calibration is what a sample records.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from perception.synthetic.design import SynthKnobs

__all__ = ["Camera", "Plane"]


@dataclass(frozen=True, slots=True)
class Camera:
    """A pinhole camera with fx = fy and no distortion; ``baseline`` in metres."""

    width: int
    height: int
    fx: float
    cx: float
    cy: float
    baseline: float

    @staticmethod
    def from_knobs(knobs: SynthKnobs) -> Camera:
        """The camera the knobs describe, its principal point at the image centre.

        Parameters
        ----------
        knobs : SynthKnobs
            ``width``, ``height``, ``fx`` and ``baseline_m``.

        Returns
        -------
        Camera
        """
        return Camera(
            width=knobs.width,
            height=knobs.height,
            fx=float(knobs.fx),
            cx=(knobs.width - 1) / 2,
            cy=(knobs.height - 1) / 2,
            baseline=float(knobs.baseline_m),
        )

    def project(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Camera-frame points → pixels.

        Parameters
        ----------
        points : (N, 3) ndarray of float64
            Metres, camera frame, z > 0.

        Returns
        -------
        (N, 2) ndarray of float64
            Pixels ``[u, v]``.
        """
        z = points[:, 2]
        return np.stack(
            [self.fx * points[:, 0] / z + self.cx, self.fx * points[:, 1] / z + self.cy], axis=1
        )

    def rays(self, uv: NDArray[np.float64]) -> NDArray[np.float64]:
        """Pixels → viewing rays.

        Parameters
        ----------
        uv : (N, 2) ndarray of float64
            Pixels ``[u, v]``.

        Returns
        -------
        (N, 3) ndarray of float64
            Rays in the camera frame with z = 1.
        """
        return np.stack(
            [(uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fx, np.ones(len(uv))],
            axis=1,
        )

    def in_frame(self, uv: NDArray[np.float64], margin: float = 0.0) -> NDArray[np.bool_]:
        """Which pixels lie in the image, ``margin`` pixels clear of its border.

        Parameters
        ----------
        uv : (N, 2) ndarray of float64
            Pixels ``[u, v]``.
        margin : float
            Pixels.

        Returns
        -------
        (N,) ndarray of bool
        """
        return (
            (uv[:, 0] >= margin)
            & (uv[:, 0] <= self.width - 1 - margin)
            & (uv[:, 1] >= margin)
            & (uv[:, 1] <= self.height - 1 - margin)
        )


@dataclass(frozen=True, slots=True)
class Plane:
    """The surface ``m · X = offset``; ``m`` points away from the camera, (e1, e2, m) right-handed.

    Plane coordinates ``(a, b)`` run along ``e1`` ≈ image x and ``e2`` ≈ image y.
    """

    origin: NDArray[np.float64]  # where the optical axis meets the plane
    m: NDArray[np.float64]
    e1: NDArray[np.float64]
    e2: NDArray[np.float64]
    tilt_deg: float

    @staticmethod
    def sample(distance: float, max_tilt_deg: float, rng: np.random.Generator) -> Plane:
        """A surface ``distance`` metres along the optical axis, tilted at random.

        Parameters
        ----------
        distance : float
            Metres from the camera, along the optical axis.
        max_tilt_deg : float
            Largest tilt against the image plane (degrees); the tilt is uniform below it, its
            azimuth uniform.
        rng : numpy.random.Generator
            Draws the tilt, then the azimuth.

        Returns
        -------
        Plane
        """
        tilt = math.radians(rng.uniform(0.0, max_tilt_deg))
        azimuth = rng.uniform(0.0, 2 * math.pi)
        m = np.array(
            [math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth), math.cos(tilt)]
        )
        e1 = np.array([1.0, 0.0, 0.0]) - m[0] * m
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(m, e1)
        return Plane(np.array([0.0, 0.0, distance]), m, e1, e2, math.degrees(tilt))

    @property
    def offset(self) -> float:
        """``m · origin``, the plane's distance from the camera centre.

        Returns
        -------
        float
            Metres.
        """
        return float(self.m @ self.origin)

    def to_camera(
        self, ab: NDArray[np.float64], height: float | NDArray[np.float64] = 0.0
    ) -> NDArray[np.float64]:
        """Plane points ``height`` metres above the surface → the camera frame.

        Parameters
        ----------
        ab : (N, 2) ndarray of float64
            Plane coordinates (metres).
        height : float or (N,) ndarray of float64
            Metres above the surface, towards the camera.

        Returns
        -------
        (N, 3) ndarray of float64
            Camera frame, metres.
        """
        h = np.asarray(height, np.float64).reshape(-1, 1)
        return self.origin + ab[:, :1] * self.e1 + ab[:, 1:2] * self.e2 - h * self.m

    def from_rays(self, rays: NDArray[np.float64]) -> NDArray[np.float64]:
        """Where rays from the camera centre meet the surface.

        Parameters
        ----------
        rays : (N, 3) ndarray of float64
            Directions in the camera frame (:meth:`Camera.rays`).

        Returns
        -------
        (N, 2) ndarray of float64
            Plane coordinates (metres).
        """
        t = self.offset / (rays @ self.m)
        rel = rays * t[:, None] - self.origin
        return np.stack([rel @ self.e1, rel @ self.e2], axis=1)
