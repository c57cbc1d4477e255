"""Work in child processes with limits: a crash, an overrun or a memory bomb fails its job,
never the service (service.jobs.sandbox, service.jobs.pool, service.jobs.kinds.scene)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from schemas.errors import InvalidGraph
from service.http.app import create_app
from service.jobs.pool import WORKS, problem_of
from service.jobs.sandbox import (
    JobCrashed,
    JobOutOfMemory,
    JobTimedOut,
    Limits,
    Sandbox,
    WorkFailed,
)
from service.settings import Settings
from tests.service.hostile_work import (
    allocate_gib,
    bug,
    pid,
    refuse,
    segfault,
    sleep_long,
    slow_crash,
)
from tests.service.test_scenes_api import _views, _wait

#: A 16-byte file that open3d's OBJ reader dies on (SIGSEGV), from the issue's probe.
MESH_PROBE = b"abcdefghijklmno\t"


@pytest.fixture(scope="module")
def sandbox():
    box = Sandbox(Limits(timeout_s=2, memory_mb=1024))
    try:
        yield box
    finally:
        box.close()


def test_work_runs_in_a_reused_child(sandbox: Sandbox) -> None:
    first = sandbox.run(pid)
    assert first != os.getpid()
    assert sandbox.run(pid) == first


def test_a_segfault_fails_the_call_and_the_next_gets_a_fresh_child(sandbox: Sandbox) -> None:
    before = sandbox.run(pid)
    with pytest.raises(JobCrashed, match="SIGSEGV") as caught:
        sandbox.run(segfault)
    assert caught.value.kind == "crashed"
    after = sandbox.run(pid)
    assert after not in (before, os.getpid())


def test_an_overrun_is_stopped_naming_the_setting(sandbox: Sandbox) -> None:
    with pytest.raises(JobTimedOut, match="LOOM_JOB_TIMEOUT_S") as caught:
        sandbox.run(sleep_long)
    assert caught.value.kind == "timeout"
    assert sandbox.run(pid) != os.getpid()


def test_a_memory_bomb_fails_naming_the_setting(sandbox: Sandbox) -> None:
    with pytest.raises(JobOutOfMemory, match="LOOM_JOB_MEMORY_MB") as caught:
        sandbox.run(allocate_gib, 4)
    assert caught.value.kind == "memory" and caught.value.status == 413
    assert sandbox.run(allocate_gib, 0) == 0


def test_a_loom_error_comes_back_as_raised(sandbox: Sandbox) -> None:
    with pytest.raises(InvalidGraph) as caught:
        sandbox.run(refuse)
    error = caught.value
    assert (error.status, error.title, error.field, error.location) == (
        422,
        "Invalid observed graph",
        "segments[1].length",
        "form",
    )
    assert error.problems == [("segments[1].length", "segment s1 has no length")]
    assert str(error) == "segments[1].length: segment s1 has no length"


def test_a_bug_keeps_its_detail_in_the_log_not_in_the_problem(sandbox: Sandbox) -> None:
    with pytest.raises(WorkFailed) as caught:
        sandbox.run(bug)
    problem = problem_of(caught.value, request_id="req-7")
    assert problem["status"] == 500 and problem["request_id"] == "req-7"
    assert "loom-secret" not in str(problem) and "Traceback" not in str(problem)


def test_a_limit_problem_names_its_kind() -> None:
    problem = problem_of(JobCrashed("the process running the work stopped"))
    assert problem["kind"] == "crashed" and problem["status"] == 422


# --------------------------------------------------------------------------- #
# Through the API


def test_the_mesh_probe_segfaults_open3d_here(tmp_path: Path) -> None:
    """The probe really crashes the reader (else the tests below would prove nothing)."""
    probe = tmp_path / "probe.obj"
    probe.write_bytes(MESH_PROBE)
    code = "import sys; from perception.scene import read_mesh; read_mesh(sys.argv[1])"
    done = subprocess.run(
        [sys.executable, "-c", code, str(probe)], capture_output=True, timeout=120
    )
    assert done.returncode == -signal.SIGSEGV


def test_a_crashing_mesh_fails_its_job_once_and_the_service_lives_on(
    settings: Settings,
) -> None:
    files = [*_views(), ("mesh", ("wall.obj", MESH_PROBE, "text/plain"))]
    with TestClient(create_app(settings)) as client:
        r = client.post("/v1/scenes", files=files, headers={"X-Request-ID": "probe-1"})
        assert r.status_code == 202, r.text
        job = _wait(client, r.headers["location"])
        assert client.get("/healthz").status_code == 200
    assert job["state"] == "failed", job
    assert job["error"]["kind"] == "crashed" and job["error"]["request_id"] == "probe-1"
    assert "LOOM_JOB_" in job["error"]["detail"]
    with TestClient(create_app(settings)) as client:  # a restart does not run it again
        again = [*_views(), ("mesh", ("..", b"v 0 0 0\n", "text/plain"))]
        r = client.post("/v1/scenes", files=again)  # the restarted workers take this one
        later = _wait(client, r.headers["location"])
        after = client.get(f"/v1/jobs/{job['id']}").json()
    assert after["state"] == "failed" and after["attempts"] == 1
    assert later["state"] == "failed"
    assert ".." in later["error"]["detail"]
    assert "loom-mesh" not in str(later["error"]) and "/tmp" not in str(later["error"])


def test_healthz_answers_while_a_hostile_job_runs(
    settings: Settings, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(WORKS, "scene", slow_crash)
    with TestClient(create_app(settings)) as client:
        r = client.post("/v1/scenes", files=_views(), data={"surface": "cylinder"})
        assert r.status_code == 202, r.text
        seen = []
        end = time.monotonic() + 120  # keeps a broken sandbox from hanging the suite
        while client.get(r.headers["location"]).json()["state"] == "processing":
            assert time.monotonic() < end
            seen.append(client.get("/healthz").status_code)
            time.sleep(0.05)
        job = client.get(r.headers["location"]).json()
        assert client.get("/healthz").status_code == 200
    assert seen and set(seen) == {200}
    assert job["state"] == "failed" and job["error"]["kind"] == "crashed"
