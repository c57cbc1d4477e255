"""``loom eval instances|stereo|scene``: the pipelines measured on public and synthetic data.

* :mod:`~service.cli.eval.instances` — one image → instances on BWH, EWD, SBHC, LABD
  (PQ_dlo, PQ, DICE, time per image).
* :mod:`~service.cli.eval.stereo` — synthetic stereo samples → matching accuracy.
* :mod:`~service.cli.eval.scene` — posed LABD views → scene network and identification.
"""
