"""perception.scene.metrics: every designed cable's route error, and the reprojection error of
the fitted curves into the views that see them (issue 17, item 4)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from perception.scene import (
    PinholeCamera,
    SceneNet,
    SceneView,
    Surfaces,
    plane_mesh,
    run_scene,
)
from perception.scene.metrics import all_cable_errors, reprojection_errors
from schemas.scene import DesignedRoute

K = np.array([[400.0, 0, 160], [0, 400.0, 120], [0, 0, 1]])


def _one_view_scene(designed: list[DesignedRoute]) -> tuple[SceneNet, Any]:
    """One camera 1 m before a wall, seeing a straight 60 cm cable at y = 0."""
    camera = PinholeCamera(K, np.eye(4), 320, 240)
    mask = np.zeros((240, 320), bool)
    mask[118:123, 40:280] = True
    image = np.where(mask[:, :, None], 255, 0).astype(np.uint8)
    wall = Surfaces((plane_mesh((0, 0, 1), (0, 0, -1)),), label="wall")
    return run_scene([SceneView("v0", image, mask, camera)], wall, designed=designed)


def test_an_unassigned_cable_counts_with_its_nearest_candidate() -> None:
    on = DesignedRoute(id="on", polyline=[[-0.3, 0, 1], [0.3, 0, 1]])
    off = DesignedRoute(id="off", polyline=[[-0.3, 0.1, 1], [0.3, 0.1, 1]])
    net, found = _one_view_scene([on, off])
    assert found is not None and len(net.routes) == 1
    by_cable = {c.cable: c for c in found}
    assert by_cable["on"].route == "r0" and by_cable["off"].route is None
    errors = all_cable_errors(net, found, [on, off])
    assert set(errors) == {"on", "off"}  # the cable left without a route still counts
    assert float(np.median(errors["on"])) < 0.005
    assert float(np.median(errors["off"])) == pytest.approx(0.1, abs=0.005)


def test_reprojection_error_grows_when_a_pose_is_wrong() -> None:
    cable = DesignedRoute(id="c0", polyline=[[-0.3, 0, 1], [0.3, 0, 1]])
    net, _ = _one_view_scene([cable])
    right = reprojection_errors(net)
    assert set(right) == {p.id for p in net.paths}
    assert max(right.values()) < 1.0  # px: the curve lies on its view's path
    # A second view 5 cm lower with the same skeleton: it sees the curve 20 px off its path
    # (f = 400 px, 1 m away), whether or not it contributed to it.
    view = net.views[0]
    moved = np.eye(4)
    moved[1, 3] = 0.05
    other = dataclasses.replace(view, name="v1", camera=PinholeCamera(K, moved, 320, 240))
    wrong = reprojection_errors(dataclasses.replace(net, views=(view, other)))
    assert min(wrong.values()) > 5.0


def test_a_view_that_does_not_see_the_curve_is_not_counted() -> None:
    cable = DesignedRoute(id="c0", polyline=[[-0.3, 0, 1], [0.3, 0, 1]])
    net, _ = _one_view_scene([cable])
    view = net.views[0]
    away = np.diag([1.0, 1.0, -1.0, 1.0])  # turned to look along −z: the wall is behind it
    away[0, 0] = -1.0  # keep it a rotation
    other = dataclasses.replace(view, name="v1", camera=PinholeCamera(K, away, 320, 240))
    both = reprojection_errors(dataclasses.replace(net, views=(view, other)))
    assert both == pytest.approx(reprojection_errors(net))
