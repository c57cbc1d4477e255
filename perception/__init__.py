"""Perception: images, masks, disparity and camera poses → observed graphs and routes.

Four pipelines share two foundations; each subpackage names the paper section it implements.

=====================  ======================================================================
``image``              reading and decoding files, cable masks (given, colour, background
                       subtraction as [Topo23]_ Eq. 2, a model), mask clean-up, Zhang–Suen
                       thinning [Zha84]_
``dlo``                [CVF-DLO]_ §III-A, shared by instances and scenes: the skeleton cut
                       into paths at its intersections (Eq. 1), End Pairs (Eqs. 2–8)
``instances``          one image → DLO routes and the 2-D observed graph: [CVF-DLO]_ §III-A,
                       §III-C (route search, Algorithm 1, Eq. 11) as published
                       (``method="faithful"``) and Loom's method (``"loom"``)
``stereo``             a stereo sample → the MST skeleton graph in 3-D → the match against a
                       design ([Topo23]_ §III)
``scene``              many views with camera poses → path3Ds on the laying surfaces, fused
                       across views, the scene route network, designed cables identified
                       ([CVF-DLO]_ §III-B, §IV-D)
``evaluation``         the public data sets and their papers' metrics ([CVF-DLO]_ §IV-C)
``synthetic``          the harness scene synthesizer (stereo samples with their truth)
=====================  ======================================================================

The pipelines import only ``image``, ``dlo``, :mod:`graphs` and :mod:`schemas`, never each other;
``synthetic`` and ``evaluation`` may import the pipelines they exercise (``tests/test_layers.py``).
Nothing here imports FastAPI or the database.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
.. [Zha84] T. Y. Zhang and C. Y. Suen, "A fast parallel algorithm for thinning digital
   patterns", Communications of the ACM 27(3):236–239, 1984.
"""
