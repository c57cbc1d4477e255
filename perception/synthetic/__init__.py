"""The harness scene synthesizer: a design and a seed → a stereo sample with its ground truth.

The scene is the station of [Topo23]_ §III: a harness lying on a work surface in a random,
non-overlapping configuration, seen by a rectified stereo camera (1216×1024, fx ≈ 1400 px,
baseline 0.25 m) 0.8–1.5 m away. A sample has what a station writes (image, background,
disparity, calibration) plus ``truth`` and the per-pixel ``segments`` label map, so every step
of the stereo pipeline (:mod:`perception.stereo`: mask → skeleton → 3D → MST graph → match)
can be scored against it.

=============  ===================================================================================
``design``     :class:`SynthKnobs` (the realism knobs, checked), :class:`SynthesisError`, the
               design as arrays with its clearance rule (step 3)
``station``    the camera and the work surface: pixels, camera frame and plane coordinates
``grow``       one attempt at a layout: the tree grown breadth-first, each segment marched with
               smooth random bends, steered clear of the cables placed so far (step 2)
``layout``     surfaces and layouts drawn until one fits, moved away when none does (steps 1,
               3); the partial view (step 4)
``cross``      crossings: leaves turned across other cables and lifted over them (step 4b)
``palette``    cable, surface and attachment colours, kept visible to background subtraction
``render``     the image, background, disparity and label map of a laid-out scene (step 5)
``truth``      the ground truth (the one place values become schema models),
               :func:`synthesize` and :func:`write_synthetic_set`
=============  ===================================================================================

Steps
-----
1. **Surface.** A plane at distance ``Z0`` along the optical axis, tilted up to
   ``max_tilt_deg``; the distance is drawn from ``distance_m``, no nearer than the design's
   size needs.
2. **Layout** (plane coordinates, metres): grown from the design's centre node, every segment
   of exactly its design length.
3. **Clearance.** Points further apart along the harness than ``G`` keep ``r₁ + r₂ + c`` apart
   in the plane; a failed segment is retried with other headings, a crowded junction whole, a
   layout restarted, and after four failed layouts the surface is moved 8 % further away; a
   design that does not fit even at the largest distance is a :class:`SynthesisError`.
4. **Partial view** (``partial=True``): the layout is shifted until a fraction in
   ``partial_fraction`` of the harness length is outside the frame.
5. **Rendering**: tubes shaded by their normals, jittered edges, disparity of the tube's top
   with noise and invalid blobs, attachments drawn over the cables.

The table's knobs (``crossings``, ``length_deviation_rel``, ``mono_colour``, ``connectors``,
``shadows``, ``edge_dropout``; docs/STEREO.md) are off by default and draw nothing then.
``length_deviation_rel`` draws the built lengths before step 1; crossings are made after the
layout fits (step 4b, before the partial shift); the rest are drawn by the renderer.

Determinism: one ``numpy.random.Generator`` seeded with ``seed`` drives everything, so the same
design, seed and knobs give the same sample, bit for bit.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from perception.synthetic.design import SynthesisError, SynthKnobs
from perception.synthetic.truth import synthesize, write_synthetic_set

__all__ = ["SynthKnobs", "SynthesisError", "synthesize", "write_synthetic_set"]
