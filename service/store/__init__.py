"""Persistence: nothing acknowledged is lost, and every result names what produced it.

* :mod:`~service.store.db` — the tables (designs and stations with immutable versions,
  jobs and their input files, results), ``JobSpec`` and the engine (SQLite or PostgreSQL).
* :mod:`~service.store.storage` — store and fetch; each function takes its session and
  commits before it returns; jobs are claimed under leases.
* :mod:`~service.store.migrate` and ``migrations/`` — Alembic, applied on start.
* :mod:`~service.store.design_cache` — parsed designs and reports per immutable version.
"""
