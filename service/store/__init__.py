"""Persistence: the database, its migrations, the store of designs, jobs and results, caches."""
