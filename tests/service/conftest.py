"""Service fixtures: the same API tests on SQLite and on a real PostgreSQL server.

PostgreSQL comes from ``LOOM_TEST_POSTGRES_URL`` (``.ci/run`` starts one), or
else from a throwaway cluster these fixtures start themselves where the server
binaries are installed. Without either, PostgreSQL cases skip saying why —
unless ``LOOM_REQUIRE_POSTGRES=1`` (CI), where they fail instead.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.http.app import create_app
from service.settings import Settings

REPO = Path(__file__).resolve().parents[2]
PG_SCRIPT = REPO / "scripts" / "pg-throwaway.sh"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def postgres_url() -> Iterator[str | None]:
    """A server URL (its ``loom`` database is the maintenance database), or None."""
    given = os.environ.get("LOOM_TEST_POSTGRES_URL")
    if given:
        yield given
        return
    folder = Path(tempfile.mkdtemp(prefix="loom-pg-"))
    folder.chmod(0o755)  # the server runs as the unprivileged `postgres` user when we are root
    try:
        started = subprocess.run(
            [str(PG_SCRIPT), "start", str(folder / "data"), str(_free_port())],
            capture_output=True,
            text=True,
            timeout=120,
        )
    except (OSError, subprocess.TimeoutExpired):
        started = None
    if started is None or started.returncode != 0:
        shutil.rmtree(folder, ignore_errors=True)
        yield None
        return
    try:
        yield started.stdout.strip()
    finally:
        subprocess.run([str(PG_SCRIPT), "stop", str(folder / "data")], timeout=60, check=False)
        shutil.rmtree(folder, ignore_errors=True)


def _fresh_database(server: str) -> tuple[str, str]:
    import psycopg

    name = f"loom_test_{uuid.uuid4().hex[:12]}"
    with psycopg.connect(server, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    base = server.rsplit("/", 1)[0]
    return f"{base}/{name}", name


def _drop_database(server: str, name: str) -> None:
    import psycopg

    with psycopg.connect(server, autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path, postgres_url: str | None):
    """A fresh, empty database of each backend."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'loom.db'}"
        return
    if postgres_url is None:
        message = (
            "no PostgreSQL: set LOOM_TEST_POSTGRES_URL or install the server "
            "(Debian: postgresql) so the tests can start a throwaway cluster"
        )
        if os.environ.get("LOOM_REQUIRE_POSTGRES") == "1":
            pytest.fail(message)
        pytest.skip(message)
    url, name = _fresh_database(postgres_url)
    try:
        yield url
    finally:
        _drop_database(postgres_url, name)


@pytest.fixture()
def settings(database_url: str, tmp_path: Path) -> Settings:
    return Settings(
        database_url=database_url,
        data_dir=tmp_path / "data",
        workers=2,
        job_lease_s=5,
        max_upload_mb=2,
        async_threshold=5000,
    )


@pytest.fixture()
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as test_client:
        yield test_client
