"""A design laid out before the camera: the one value the layout makes and the renderer draws."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from perception.synthetic.design import Design
from perception.synthetic.grow import Layout
from perception.synthetic.station import Camera, Plane

__all__ = ["Scene"]


@dataclass(frozen=True, slots=True)
class Scene:
    """A design laid out on the work surface before the camera: what the renderer draws."""

    design: Design
    camera: Camera
    plane: Plane
    layout: Layout

    def centrelines_px(self) -> list[NDArray[np.float64]]:
        """Each segment's centreline (at height r above the surface) projected to pixels.

        Returns
        -------
        list of (P, 2) ndarray of float64
            Pixels ``[u, v]``, one polyline per segment in design order.
        """
        return [
            self.camera.project(
                self.plane.to_camera(path, self.layout.heights(k, float(self.design.radii[k])))
            )
            for k, path in enumerate(self.layout.paths)
        ]
