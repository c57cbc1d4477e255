"""Benchmark: many views → scene route network → designed cables (CVF-DLO §IV-D, LABD-Syn).

Run: ``.venv/bin/python bench/scene.py [MESHFILE]`` (``LOOM_DATA``, default ``../shared/data``).

Each row is ``loom eval scene`` (the same function) with one laying surface, run one after the
other on the same machine. The measurements come first: the data README's cabin cylinder, a
mesh file (``MESHFILE``; without it the same cylinder written as a PLY, which checks the mesh
reader and must give the cylinder's row), and none (triangulation across views); then the
control that must fail (the cylinder with every view given another view's mask,
``--shuffle-masks 0``); the cylinder with every camera pose turned by 0.5° and moved by 5 mm
(``pose_noise=(0.5, 0.005, 0)``: a pose tracker's drift, the robustness issue 17 asks for); the
design ribbons last, labelled: a surface built from the design, for
checking the pipeline, not a measurement. Beside them the paper's LABD figures: 84 candidate
routes with the 14 cables among them, error mostly under 20 mm (its Fig. 8; the paper used the
scan and 20 views, the public copy has 19). "ident. mm" pools the identified cables, "all mm"
every designed cable (its assigned route, or its nearest candidate). Times are the whole run,
reading included, and depend on the machine's load.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from service.cli.eval.scene import ANCHORS, evaluate_scene  # noqa: E402


def _cylinder_ply(folder: Path) -> Path:
    """The README's cylinder as a mesh file, for the mesh row when none is given."""
    import open3d as o3d

    from perception.scene.surfaces import labd_cylinder

    cylinder = labd_cylinder()
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(cylinder.vertices.copy()),
        o3d.utility.Vector3iVector(cylinder.triangles.astype("int32")),
    )
    path = folder / "cylinder.ply"
    o3d.io.write_triangle_mesh(path, mesh)
    return path


def _mm(x: float | None) -> str:
    return "—" if x is None else f"{1000 * x:.1f}"


def _row(label: str, r: dict[str, Any]) -> str:
    px = r["reprojection_error_px_median"]
    return (
        f"{label:<26} {r['views']:>5} {r['candidate_routes']:>5} "
        f"{r['cables_identified']:>5}/{r['cables_designed']:<3} "
        f"{_mm(r['route_error_median_m']):>6} {_mm(r['route_error_p90_m']):>6} "
        f"{_mm(r['route_error_all_median_m']):>6} {_mm(r['route_error_all_p90_m']):>6} "
        f"{'—' if px is None else f'{px:.2f}':>6} {r['seconds']:>6.2f}"
    )


def main() -> None:
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data")) / "cvf-dlo"
    root, design = data / "LABD_Syn", data / "LABD_design_cables"
    if not root.is_dir() or not design.is_dir():
        print(f"no LABD data under {data}")
        return
    header = (
        f"{'surface':<26} {'views':>5} {'cand.':>5} {'ident.':>9} "
        f"{'ident. mm':>13} {'all mm':>13} {'rep px':>6} {'sec':>6}\n"
        f"{'':<26} {'':>5} {'':>5} {'':>9} {'med':>6} {'p90':>6} {'med':>6} {'p90':>6}"
    )
    print(header)
    print("-" * len(header.splitlines()[0]))
    with tempfile.TemporaryDirectory() as tmp:
        mesh = Path(sys.argv[1]) if len(sys.argv) > 1 else _cylinder_ply(Path(tmp))
        rows: list[tuple[str, dict[str, Any]]] = [
            ("cylinder", {"surface": "cylinder"}),
            (f"mesh ({mesh.name})", {"surface": str(mesh)}),
            ("none", {"surface": "none"}),
            ("control: shuffled masks", {"surface": "cylinder", "shuffle": 0}),
            ("cylinder, poses 0.5°/5 mm", {"surface": "cylinder", "pose_noise": (0.5, 0.005, 0)}),
            ("ribbon (not a measure)", {"surface": "ribbon"}),
        ]
        for label, kwargs in rows:
            print(_row(label, evaluate_scene(root, design, **kwargs)), flush=True)
    print(
        f"{'paper':<26} {20:>5} {ANCHORS['candidate_routes']:>5} "
        f"{ANCHORS['cables']:>5}/{ANCHORS['cables']:<3} {ANCHORS['error']}"
    )
    print("ribbon: a surface built from the design: for checking the pipeline, not a measurement")


if __name__ == "__main__":
    main()
