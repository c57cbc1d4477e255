"""Everything with I/O: the HTTP service, the store, the jobs and the ``loom`` CLI.

The perception pipelines and the graph algorithms know nothing of requests, databases or
files; this package feeds them and keeps what they find. Its layers run one way (checked
by ``tests/test_layers.py``): ``store`` ← ``jobs`` ← ``http``, and ``cli`` on top.

* :mod:`service.http` — the FastAPI app: routes (``api/``), middlewares, problem bodies.
* :mod:`service.store` — the database: designs, stations, jobs, results; migrations.
* :mod:`service.jobs` — typed job requests, the work of each kind, run in a request or by
  the worker pool; :mod:`service.jobs.submit` is what the job routes do.
* :mod:`service.cli` — ``loom serve|topology|match|synth|graph|eval``.
* :mod:`service.reports` — the wire reports of designs and matches (CLI and HTTP alike).
* :mod:`service.settings` — ``LOOM_*`` settings; :mod:`service.version` — the version.
"""
