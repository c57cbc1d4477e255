"""The ``loom`` command line.

* :mod:`~service.cli.main` — the parser (one builder per command group) and the commands
  ``serve``, ``topology``, ``match``, ``eval instances``.
* :mod:`~service.cli.stereo` — ``synth``, ``graph``, ``match --sample``, ``eval stereo``.
* :mod:`~service.cli.scene` — the ``eval scene`` arguments.
* :mod:`~service.cli.args` — shared argument types; :mod:`~service.cli.files` — bounded
  file reading, with errors naming the option, the file and what was expected;
  :mod:`~service.cli.output` — what ``loom match --json`` prints, and how errors are printed.
* :mod:`~service.cli.eval` — the evaluations behind ``loom eval``.
"""

from service.cli.main import main

__all__ = ["main"]
