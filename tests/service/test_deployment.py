"""Deployment: the compose file and Dockerfile say what they must; two replicas share jobs.

Docker does not run on this machine, so the files are checked for content; the
replica test runs two real ``loom serve`` processes against one PostgreSQL.
"""

from __future__ import annotations

import os
import random
import time
import urllib.request
from pathlib import Path

import pytest
import yaml

from graphs.examples import observe, paper_harness
from graphs.topology import build_topology
from tests.service.live import call, free_port, serve

DOCKER = Path(__file__).resolve().parents[2] / "docker"


def test_compose_names_service_database_volume_and_health_check() -> None:
    compose = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    services = compose["services"]
    replicas = [s for name, s in services.items() if name.startswith("loom")]
    assert len(replicas) == 2
    for replica in replicas:
        assert "healthcheck" in replica and "/readyz" in " ".join(replica["healthcheck"]["test"])
        assert replica["environment"]["LOOM_DATABASE_URL"].startswith("postgresql://")
        assert replica["build"]["dockerfile"] == "docker/Dockerfile"
        assert replica["depends_on"]["db"]["condition"] == "service_healthy"
    ports = {tuple(s["ports"]) for s in replicas}
    assert len(ports) == 2  # each replica its own port
    db = services["db"]
    assert db["image"].startswith("postgres") and "healthcheck" in db
    assert any(v.startswith("loom-db:") for v in db["volumes"]) and "loom-db" in compose["volumes"]


def test_dockerfile_is_slim_non_root_with_libusb_and_health_check() -> None:
    text = (DOCKER / "Dockerfile").read_text()
    assert "FROM python:3.11-slim" in text
    assert "libusb-1.0-0" in text
    assert "\nUSER " in text and "USER root" not in text
    assert "HEALTHCHECK" in text and "/healthz" in text


def test_two_replicas_run_each_job_exactly_once(database_url: str, tmp_path: Path) -> None:
    if not database_url.startswith("postgresql"):
        pytest.skip("replicas share a PostgreSQL database; SQLite is the single-process store")
    bases, processes = [], []
    for i in range(2):
        port = free_port()
        env = {
            **os.environ,
            "LOOM_DATABASE_URL": database_url,
            "LOOM_WORKERS": "3",
            "LOOM_DATA_DIR": str(tmp_path / f"r{i}"),
        }
        processes.append(serve(env, port, tmp_path / f"replica{i}.log"))
        bases.append(f"http://127.0.0.1:{port}")
    try:
        status, created = call(bases[0], "POST", "/v1/topologies", paper_harness().to_json_dict())
        assert status == 201
        tid = created["id"]
        g = observe(build_topology(paper_harness()), rng=random.Random(4), noise=0.05).graph
        graph = {
            "nodes": [{"id": n} for n in g.nodes],
            "segments": [
                {"id": e.id, "from": e.a, "to": e.b, "length": e.length} for e in g.segments
            ],
        }
        jobs = []
        for i in range(60):  # a burst, split across both replicas
            status, accepted = call(
                bases[i % 2],
                "POST",
                f"/v1/topologies/{tid}/matches?part_id=burst&k=1",
                graph,
                {"Prefer": "respond-async"},
            )
            assert status == 202
            jobs.append(accepted["job_id"])
        deadline = time.monotonic() + 120
        pending = set(jobs)
        while pending and time.monotonic() < deadline:
            for job_id in list(pending):
                job = call(bases[0], "GET", f"/v1/jobs/{job_id}")[1]
                if job["state"] != "processing":
                    assert job["state"] == "completed" and job["attempts"] == 1, job
                    pending.discard(job_id)
            time.sleep(0.1)
        assert not pending, f"{len(pending)} jobs never finished"
        status, results = call(bases[1], "GET", "/v1/results?part_id=burst&limit=500")
        assert results["count"] == len(jobs)  # one result per job: none lost, none doubled
        assert sorted(r["job_id"] for r in results["items"]) == sorted(jobs)
        metrics = [urllib.request.urlopen(b + "/metrics").read().decode() for b in bases]
        ran = [
            float(line.split()[-1])
            for text in metrics
            for line in text.splitlines()
            if line.startswith("loom_match_duration_seconds_count")
        ]
        assert sum(ran) == len(jobs) and all(r > 0 for r in ran)  # both replicas took work
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(30)
