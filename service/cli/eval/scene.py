"""``loom eval scene``: many views → scene route network → designed cables, on LABD-Syn.

The run of [CVF-DLO]_ §IV-D: every view of ``--root`` (``imgs/``, ``masks/``, ``json/``
poses) is projected onto the chosen laying surface, the path3Ds are fused across views, the
route search gives the candidate routes, and each designed cable of ``--design``
(``W0x_y.json``) is assigned one candidate (:func:`perception.scene.identify`).

Keys (``--json``): ``views``, ``candidate_routes``, ``cables_designed``,
``cables_identified`` (the assigned route lies within 30 mm of ≥ 80 % of the designed
centreline, and no other cable has it), ``route_error_median_m`` / ``route_error_p90_m``
(200 points spread along each identified route, distance to the nearest point of its
designed centreline, pooled over the cables, as [CVF-DLO]_ Fig. 8),
``route_error_all_median_m`` / ``route_error_all_p90_m`` (the same, pooled over *every*
designed cable: its assigned route, identified or not, or without one its nearest candidate —
:func:`perception.scene.metrics.all_cable_errors` — so identifying fewer cables cannot look
better), ``reprojection_error_px_median`` (median over the network's path3Ds of each one's
median pixel distance, projected into every view that sees it, to its skeleton paths:
:func:`perception.scene.metrics.reprojection_errors`), ``per_cable``, ``seconds`` (the whole
run, reading and imports done inside included), plus ``surface``, ``principal_point``,
``shuffle_masks``, ``pose_noise``, ``problems`` (one line per view that was left out or stands
alone) and ``warnings``.

``--surface ribbon`` is a surface built from the design: for checking the pipeline, not a
measurement (every ray that hits a ribbon lands within 30 mm of a designed centreline); its
runs carry a warning. ``--shuffle-masks SEED`` is the control that must fail: each view gets
another view's mask (a derangement drawn with ``SEED``), and almost nothing may be identified.
``pose_noise=(DEG, M, SEED)`` (:func:`perturb_poses`) turns every camera by ``DEG`` degrees
and moves it by ``M`` metres, as a pose tracker's drift would.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from schemas.errors import LoomError

__all__ = [
    "RIBBON_WARNING",
    "SURFACE_CHOICES",
    "MissingScene",
    "evaluate_scene",
    "load_surfaces",
    "perturb_poses",
    "print_scene_report",
    "read_labd_views",
    "shuffle_masks",
]

#: ``--surface`` choices besides a mesh file.
SURFACE_CHOICES = ("ribbon", "cylinder", "none")
#: The LABD figures of [CVF-DLO]_ §IV-D.
ANCHORS = {"candidate_routes": 84, "cables": 14, "error": "mostly < 20 mm (Fig. 8)"}
#: What ``--surface ribbon`` is (``--help``, the docs and the warning of every ribbon run).
RIBBON_WARNING = (
    "--surface ribbon is a surface built from the design: for checking the pipeline, "
    "not a measurement"
)


class MissingScene(LoomError):
    """A scene folder without views, or a design folder without cables."""

    status = 422
    title = "Scene not found"


def read_labd_views(
    root: Path,
    *,
    principal_point: str = "center",
    progress: Callable[[int, int, str], None] | None = None,
) -> list[Any]:
    """LABD's views: ``imgs/{stem}.png``, ``masks/{stem}.png``, ``json/{stem}.json``.

    A view whose files are missing or broken, or whose pose is not rigid, comes back as a
    failed view (:func:`perception.scene.failed_view`) with the reason; the others as
    :class:`perception.scene.SceneView`, in natural order of their stems.
    """
    from perception.image.io import read_image, read_mask
    from perception.scene import SceneView, failed_view, read_holo_pose

    poses = sorted((root / "json").glob("*.json"), key=lambda p: _natural(p.stem))
    if not poses:
        raise MissingScene(f"no pose files under {root / 'json'}", field="root", location="query")
    out: list[Any] = []
    for i, pose in enumerate(poses):
        stem = pose.stem
        try:
            image_path = _first(root / "imgs", stem)
            mask_path = _first(root / "masks", stem)
            if image_path is None or mask_path is None:
                missing = "image" if image_path is None else "mask"
                out.append(failed_view(stem, f"no {missing} file for view {stem}"))
                continue
            image = read_image(image_path, field=f"{stem}.image")
            mask = read_mask(mask_path, field=f"{stem}.mask")
            camera = read_holo_pose(
                pose.read_bytes(),
                width=image.shape[1],
                height=image.shape[0],
                principal_point=principal_point,  # type: ignore[arg-type]
                field=f"{stem}.pose",
            )
            if mask.shape != image.shape[:2]:
                out.append(
                    failed_view(stem, f"mask {mask.shape} and image {image.shape[:2]} differ")
                )
                continue
            out.append(SceneView(stem, image, mask, camera))
        except LoomError as exc:
            out.append(failed_view(stem, str(exc)))
        if progress is not None:
            progress(i + 1, len(poses), stem)
    return out


def shuffle_masks(views: Sequence[Any], seed: int) -> list[Any]:
    """The views with their masks deranged: each loaded view gets another loaded view's mask.

    The control that must fail: a pipeline that identifies cables from masks that belong to
    other cameras is reading the design, not the images. The derangement is drawn with
    ``numpy.random.default_rng(seed)`` (uniform permutations until none has a fixed point);
    failed views and a scene of fewer than two loaded views are left as they are. A mask of
    another size is resized to the view's (nearest neighbour).
    """
    from perception.scene import SceneView

    loaded = [i for i, v in enumerate(views) if isinstance(v, SceneView)]
    out = list(views)
    if len(loaded) < 2:
        return out
    rng = np.random.default_rng(seed)
    while True:
        perm = rng.permutation(len(loaded))
        if not np.any(perm == np.arange(len(loaded))):
            break
    for k, i in enumerate(loaded):
        v, mask = views[i], views[loaded[perm[k]]].mask
        if mask.shape != v.mask.shape:
            (h, w), (hv, wv) = mask.shape, v.mask.shape
            mask = mask[(np.arange(hv) * h) // hv][:, (np.arange(wv) * w) // wv]
        out[i] = SceneView(v.name, v.image, mask, v.camera)
    return out


def perturb_poses(views: Sequence[Any], degrees: float, metres: float, seed: int) -> list[Any]:
    """The views with every camera pose perturbed: turned by ``degrees`` and moved by ``metres``.

    How robust the scene is to the tracking error of a pose-aware camera (a HoloLens drifts by
    a few millimetres and tenths of a degree): each loaded view's camera is turned about its
    own centre by exactly ``degrees`` about a random axis, and its centre moved by exactly
    ``metres`` in a random direction (both uniform on the sphere, drawn with
    ``numpy.random.default_rng(seed)`` in view order). Intrinsics, images and masks stay;
    failed views are left as they are.

    Raises
    ------
    LoomError
        A negative angle or distance.
    """
    from perception.scene import PinholeCamera, SceneView

    if degrees < 0 or metres < 0:
        raise LoomError(
            f"pose noise must not be negative, got {degrees}°, {metres} m", field="pose_noise"
        )
    rng = np.random.default_rng(seed)
    out = list(views)
    for i, v in enumerate(views):
        if not isinstance(v, SceneView):
            continue
        axis, shift = rng.normal(size=3), rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        shift *= metres / np.linalg.norm(shift)
        a = np.radians(degrees)
        cross = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        turn = np.eye(3) + np.sin(a) * cross + (1 - np.cos(a)) * (cross @ cross)  # Rodrigues
        pose = v.camera.pose.copy()
        pose[:3, :3] = turn @ pose[:3, :3]
        pose[:3, 3] += shift
        camera = PinholeCamera(v.camera.K, pose, v.camera.width, v.camera.height)
        out[i] = SceneView(v.name, v.image, v.mask, camera)
    return out


def load_surfaces(
    surface: str,
    *,
    designed: Sequence[Any] = (),
    orientation: str = "wall",
) -> Any:
    """The laying surfaces a ``--surface`` choice names (``None`` for ``none``).

    Raises
    ------
    InvalidSurface
        ``ribbon`` without designed routes, or a mesh file that fails to load.
    """
    from perception.scene import InvalidSurface, Surfaces, labd_cylinder, read_mesh, ribbons

    if surface == "none":
        return None
    if surface == "cylinder":
        return Surfaces((labd_cylinder(),), label="cylinder")
    if surface == "ribbon":
        if not designed:
            raise InvalidSurface("ribbons need designed routes (--design)", field="surface")
        meshes = ribbons(
            [(d.id, d.polyline) for d in designed],
            orientation=orientation,  # type: ignore[arg-type]
        )
        return Surfaces(tuple(meshes), label="ribbon", opaque=False)
    return Surfaces((read_mesh(surface),), label=Path(surface).name)


def evaluate_scene(
    root: Path,
    design: Path,
    *,
    surface: str = "ribbon",
    principal_point: str = "center",
    orientation: str = "wall",
    refine: bool = True,
    plot: Path | None = None,
    shuffle: int | None = None,
    pose_noise: tuple[float, float, int] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, Any]:
    """Run the scene pipeline on a LABD-style folder and score it; the keys of ``--json``.

    ``shuffle``: a seed for :func:`shuffle_masks` (the control), ``None`` for the real masks.
    ``pose_noise``: ``(degrees, metres, seed)`` for :func:`perturb_poses`, ``None`` for the
    poses as read.
    """
    start = time.perf_counter()
    from perception.scene import read_design_dir, run_scene, scene_png, view_reports
    from perception.scene.metrics import all_cable_errors, reprojection_errors

    if not Path(design).is_dir():
        raise MissingScene(f"no such design folder: {design}", field="design", location="query")
    designed = read_design_dir(design)
    views = read_labd_views(Path(root), principal_point=principal_point, progress=progress)
    if shuffle is not None:
        views = shuffle_masks(views, shuffle)
    if pose_noise is not None:
        views = perturb_poses(views, *pose_noise)
    surfaces = load_surfaces(surface, designed=designed, orientation=orientation)
    net, found = run_scene(views, surfaces, designed=designed, refine=refine)
    assert found is not None
    per_cable, pooled = _per_cable(net, found, designed)
    errors_all = np.concatenate(pooled) if pooled else np.empty(0)
    every = list(all_cable_errors(net, found, designed).values())
    errors_every = np.concatenate(every) if every else np.empty(0)
    reprojection = list(reprojection_errors(net).values())
    warnings = [RIBBON_WARNING] if surface == "ribbon" else []
    if shuffle is not None:
        warnings.append(
            f"--shuffle-masks {shuffle}: every view has another view's mask (a control that "
            "must identify almost nothing)"
        )
    reports = view_reports(net)
    problems = [f"{v.name}: {v.problem}" for v in reports if v.problem]
    seconds = time.perf_counter() - start
    if plot is not None:  # drawing is output, not part of the timed run
        plot.parent.mkdir(parents=True, exist_ok=True)
        plot.write_bytes(scene_png(net, found, designed))
    return {
        "views": len(views),
        "surface": surface,
        "principal_point": principal_point,
        "candidate_routes": len(net.routes),
        "cables_designed": len(designed),
        "cables_identified": sum(c.identified for c in found),
        "route_error_median_m": float(np.median(errors_all)) if len(errors_all) else None,
        "route_error_p90_m": float(np.percentile(errors_all, 90)) if len(errors_all) else None,
        "route_error_all_median_m": _stat(errors_every, 50),
        "route_error_all_p90_m": _stat(errors_every, 90),
        "reprojection_error_px_median": _stat(np.asarray(reprojection), 50),
        "shuffle_masks": shuffle,
        "pose_noise": None if pose_noise is None else list(pose_noise),
        "per_cable": per_cable,
        "problems": problems,
        "warnings": warnings,
        "seconds": seconds,
    }


def _stat(values: Any, q: float) -> float | None:
    """A percentile, ``None`` of nothing."""
    return float(np.percentile(values, q)) if len(values) else None


def _per_cable(
    net: Any, found: Sequence[Any], designed: Sequence[Any]
) -> tuple[list[dict[str, Any]], list[Any]]:
    """The ``per_cable`` rows, and the route errors of the identified cables to pool."""
    from perception.scene import route_error

    by_route = {r.id: r for r in net.routes}
    design_line = {d.id: np.asarray(d.polyline, float) for d in designed}
    pooled = []
    per_cable = []
    for c in found:
        errors = None
        if c.route is not None:
            errors = route_error(by_route[c.route].polyline, design_line[c.cable])
            if c.identified:
                pooled.append(errors)
        per_cable.append(
            {
                "cable": c.cable,
                "route": c.route,
                "identified": c.identified,
                "coverage": round(c.coverage, 4),
                "terminal_distance_m": [round(x, 4) for x in c.terminal_distance],
                "error_median_m": None if errors is None else float(np.median(errors)),
                "error_p90_m": None if errors is None else float(np.percentile(errors, 90)),
                "excursions": [[round(a, 3), round(b, 3), round(m, 4)] for a, b, m in c.excursions],
            }
        )
    return per_cable, pooled


def print_scene_report(report: dict[str, Any], stream: TextIO = sys.stdout) -> None:
    """The human table of :func:`evaluate_scene`'s report."""

    def mm(x: float | None) -> str:
        return "—" if x is None else f"{1000 * x:.1f}"

    w = stream.write
    w(
        f"LABD scene ({report['surface']} surface): {report['views']} views, "
        f"{report['candidate_routes']} candidate routes (paper: {ANCHORS['candidate_routes']}), "
        f"{report['cables_identified']}/{report['cables_designed']} cables identified, "
        f"{report['seconds']:.2f} s\n"
    )
    w(
        f"route error: median {mm(report['route_error_median_m'])} mm, "
        f"p90 {mm(report['route_error_p90_m'])} mm (paper: {ANCHORS['error']}); "
        f"over all {report['cables_designed']} cables: median "
        f"{mm(report['route_error_all_median_m'])} mm, p90 {mm(report['route_error_all_p90_m'])}"
        " mm\n"
    )
    px = report["reprojection_error_px_median"]
    w(f"reprojection error: median {'—' if px is None else f'{px:.2f}'} px over the path3Ds\n")
    widths = [("cable", "<8"), ("route", ">6"), ("ok", ">3"), ("cover", ">6")]
    widths += [("med mm", ">7"), ("p90 mm", ">7"), ("ends mm", ">13")]
    w(" ".join(format(name, spec) for name, spec in widths) + "\n")
    for c in report["per_cable"]:
        ends = "/".join(f"{1000 * x:.0f}" for x in c["terminal_distance_m"]) or "—"
        w(
            f"{c['cable']:<8} {c['route'] or '—':>6} {'yes' if c['identified'] else 'no':>3} "
            f"{100 * c['coverage']:>5.1f}% {mm(c['error_median_m']):>7} "
            f"{mm(c['error_p90_m']):>7} {ends:>13}\n"
        )
    for line in report["problems"]:
        w(f"  note: {line}\n")
    for line in report["warnings"]:
        w(f"  warning: {line}\n")


def _first(folder: Path, stem: str) -> Path | None:
    for suffix in (".png", ".jpg", ".jpeg"):
        path = folder / f"{stem}{suffix}"
        if path.is_file():
            return path
    return None


def _natural(text: str) -> tuple[Any, ...]:
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text))
