"""Nothing acknowledged is lost: SIGKILL the server mid-job, start it again, and look.

A real ``loom serve`` process, on SQLite and on PostgreSQL. The job was
acknowledged (202) before the kill; after the restart its lease expires and it
is run again, once, to completion; the design and the result are there.
"""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

from graphs.examples import observe, random_tree_edges
from graphs.topology import build_topology
from tests.factories import design
from tests.service.live import call, free_port, serve


def _slow_match() -> tuple[dict, dict]:
    rng = random.Random(3)
    edges = random_tree_edges(6000, rng)
    spec = design(edges, [rng.uniform(0.05, 1.0) for _ in edges])
    g = observe(build_topology(spec), rng=rng, noise=0.05).graph
    graph = {
        "units": "m",
        "nodes": [{"id": n} for n in g.nodes],
        "segments": [{"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments],
    }
    return spec.to_json_dict(), graph


def test_sigkill_mid_job_loses_nothing(database_url: str, tmp_path: Path) -> None:
    env = {
        **os.environ,
        "LOOM_DATABASE_URL": database_url,
        "LOOM_DATA_DIR": str(tmp_path / "data"),
        "LOOM_WORKERS": "1",
        "LOOM_JOB_LEASE_S": "1.5",
        "LOOM_MAX_UPLOAD_MB": "64",
    }
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    log = tmp_path / "server.log"
    document, graph = _slow_match()
    server = serve(env, port, log)
    try:
        status, created = call(base, "POST", "/v1/topologies", document)
        assert status == 201, created
        tid = created["id"]
        status, accepted = call(
            base,
            "POST",
            f"/v1/topologies/{tid}/matches?k=30&part_id=crash",
            graph,
            {"Prefer": "respond-async"},
        )
        assert status == 202, accepted
        job_id = accepted["job_id"]
        deadline = time.monotonic() + 30
        while call(base, "GET", f"/v1/jobs/{job_id}")[1]["started_at"] is None:
            assert time.monotonic() < deadline, "the job never started"
            time.sleep(0.02)
        time.sleep(0.3)
        assert call(base, "GET", f"/v1/jobs/{job_id}")[1]["state"] == "processing"
    finally:
        server.send_signal(signal.SIGKILL)
        server.wait(30)

    server = serve(env, port, log)
    try:
        deadline = time.monotonic() + 120
        while True:
            job = call(base, "GET", f"/v1/jobs/{job_id}")[1]
            if job["state"] != "processing":
                break
            assert time.monotonic() < deadline, "the job was not run again"
            time.sleep(0.2)
        assert job["state"] == "completed", job
        assert job["attempts"] == 2
        status, result = call(base, "GET", f"/v1/results/{job['result_id']}")
        assert status == 200 and result["part_id"] == "crash"
        assert len(result["content"]["alternatives"]) == 30
        assert call(base, "GET", f"/v1/topologies/{tid}")[0] == 200
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(30)
