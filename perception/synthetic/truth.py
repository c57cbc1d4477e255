"""The ground truth of a synthetic sample, and the sample itself (one, or a set on disk).

This is the one place where the synthesizer's values become schema models: what the layout
placed and the renderer drew is measured here as a :class:`schemas.sample.SampleTruth` (each
segment's 3D length along its centreline, the share of it in view, whether it leaves the frame;
each node's position and pixel; each attachment's; the surface), the camera becomes the
sample's :class:`schemas.sample.StereoCalibration`, and everything is put together as a
:class:`perception.stereo.sample.StereoSample`. A set on disk is a folder per sample, sample
``i`` made with seed ``seed + i``, so any one sample of a set can be remade alone.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from graphs.topology import Topology
from perception.stereo.sample import StereoSample, write_sample
from perception.synthetic.design import SynthesisError, SynthKnobs, built_design, design_of
from perception.synthetic.layout import lay_out
from perception.synthetic.render import Attachment, render
from perception.synthetic.scene import Scene
from perception.synthetic.station import Camera
from schemas.sample import (
    SampleTruth,
    StereoCalibration,
    TruthAttachment,
    TruthNode,
    TruthSegment,
    TruthSurface,
)
from schemas.topology import HarnessTopology

__all__ = ["sample_truth", "synthesize", "write_synthetic_set"]


def synthesize(
    topology: Topology | HarnessTopology,
    *,
    seed: int,
    knobs: SynthKnobs | None = None,
) -> StereoSample:
    """Make one synthetic stereo sample of a design.

    Parameters
    ----------
    topology : Topology or HarnessTopology
        The design (a tree; every segment needs a length).
    seed : int
        ≥ 0; the same seed and knobs give the same sample, bit for bit.
    knobs : SynthKnobs, optional
        Realism knobs; the defaults when omitted.

    Returns
    -------
    StereoSample
        ``image``, ``background``, ``disparity``, ``calibration``, ``truth`` and ``segments``
        (``mask`` is None: derive it from the background, or take ``segments > 0`` as truth).

    Raises
    ------
    SynthesisError
        A negative seed, a segment without length, or a design that does not fit the field
        of view at the largest distance.
    InvalidTopology, NotATree
        A design that is not a valid tree.
    """
    knobs = SynthKnobs() if knobs is None else knobs
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SynthesisError(f"seed must be an integer ≥ 0, got {seed!r}", field="seed")
    design = design_of(topology, knobs)
    rng = np.random.default_rng(seed)
    design = built_design(design, knobs, rng)  # draws only with length_deviation_rel > 0
    scene = lay_out(design, knobs, rng)
    drawn = render(scene, knobs, rng)
    return StereoSample(
        image=drawn.image,
        disparity=drawn.disparity,
        calibration=_calibration(scene.camera),
        background=drawn.background,
        mask=None,
        truth=sample_truth(scene, drawn.attachments, knobs, seed),
        segments=drawn.segments,
    )


def write_synthetic_set(
    topology: Topology | HarnessTopology,
    out_dir: str | Path,
    *,
    seed: int,
    count: int = 1,
    knobs: SynthKnobs | None = None,
    progress: Callable[[int, int, Path], None] | None = None,
) -> list[Path]:
    """Synthesize ``count`` samples into ``out_dir/sample_{i:04d}/``.

    Sample ``i`` uses seed ``seed + i``, so any one sample of a set can be remade alone
    (``--seed S --count N`` sample 3 is ``--seed S+3 --count 1`` sample 0).

    Parameters
    ----------
    topology : Topology or HarnessTopology
        The design, as :func:`synthesize` takes it.
    out_dir : str or Path
        Made if missing; existing sample folders are overwritten.
    seed : int
        ≥ 0, the seed of the first sample.
    count : int
        ≥ 1.
    knobs : SynthKnobs, optional
        The same for every sample; the defaults when omitted.
    progress : callable, optional
        ``progress(i, count, folder)``, called after sample ``i`` is written.

    Returns
    -------
    list of Path
        The sample folders, in seed order.

    Raises
    ------
    SynthesisError
        A bad count or seed, or as :func:`synthesize`.
    """
    if not isinstance(count, int) or count < 1:
        raise SynthesisError(f"count must be an integer ≥ 1, got {count!r}", field="count")
    if not isinstance(seed, int) or seed < 0:
        raise SynthesisError(f"seed must be an integer ≥ 0, got {seed!r}", field="seed")
    out = Path(out_dir)
    folders = []
    for i in range(count):
        sample = synthesize(topology, seed=seed + i, knobs=knobs)
        folder = write_sample(out / f"sample_{i:04d}", sample)
        folders.append(folder)
        if progress is not None:
            progress(i, count, folder)
    return folders


def sample_truth(
    scene: Scene, attachments: list[Attachment], knobs: SynthKnobs, seed: int
) -> SampleTruth:
    """What a synthetic sample shows, as ``truth.json`` records it.

    Parameters
    ----------
    scene : Scene
        The design as laid out.
    attachments : list of Attachment
        As the renderer placed them.
    knobs : SynthKnobs
        Recorded as they were.
    seed : int
        Recorded: with the knobs and the design it remakes the sample.

    Returns
    -------
    SampleTruth
        Lengths and positions in metres (camera frame), pixels as ``(u, v)``.
    """
    design, camera, plane, layout = scene.design, scene.camera, scene.plane, scene.layout
    segments = []
    for k, path in enumerate(layout.paths):
        r = float(design.radii[k])
        xyz = plane.to_camera(path, layout.heights(k, r))
        length = float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())
        inside = camera.in_frame(camera.project(xyz))
        steps = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
        seen = float(steps[inside[:-1] & inside[1:]].sum()) / length
        seen = min(1.0, max(0.0, seen))
        segments.append(
            TruthSegment(
                id=design.segment_ids[k],
                label=k + 1,
                length_m=length,
                visible_fraction=seen,
                truncated=bool(not inside.all()),
            )
        )
    nodes = []
    for i, node_id in enumerate(design.node_ids):
        r = float(design.radii[list(design.incident[i])].max())
        xyz = plane.to_camera(layout.nodes[i][None, :], r)
        uv = camera.project(xyz)
        pixel = (float(uv[0, 0]), float(uv[0, 1])) if camera.in_frame(uv)[0] else None
        nodes.append(TruthNode(id=node_id, position_m=_vec3(xyz[0]), pixel=pixel))
    atts = []
    for att in attachments:
        xyz = plane.to_camera(att.centre_ab[None, :], att.height)
        uv = camera.project(xyz)[0]
        atts.append(
            TruthAttachment(
                segment=design.segment_ids[att.segment],
                shape="box" if att.shape == "box" else "disc",
                size_m=att.size,
                position_m=_vec3(xyz[0]),
                pixel=(float(uv[0]), float(uv[1])),
            )
        )
    surface = TruthSurface(
        point_m=_vec3(plane.origin),
        normal=_vec3(-plane.m),
        tilt_deg=plane.tilt_deg,
    )
    return SampleTruth(
        topology=design.spec,
        seed=seed,
        knobs=knobs.to_json(),
        surface=surface,
        segments=segments,
        nodes=nodes,
        attachments=atts,
    )


def _calibration(camera: Camera) -> StereoCalibration:
    """The camera as the sample's calibration (rectified, fx = fy)."""
    return StereoCalibration(
        width=camera.width,
        height=camera.height,
        fx=camera.fx,
        fy=camera.fx,
        cx=camera.cx,
        cy=camera.cy,
        baseline_m=camera.baseline,
    )


def _vec3(values: NDArray[np.float64]) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats."""
    return (float(values[0]), float(values[1]), float(values[2]))
