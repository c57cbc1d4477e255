"""Everything with I/O: the FastAPI app, settings, storage, jobs and the CLI."""
