"""Job claiming under leases, on SQLite and PostgreSQL: once, re-run once, then aborted."""

from __future__ import annotations

import threading
import time
from collections import Counter

import pytest

from service.store import storage
from service.store.db import JobSpec, make_engine, make_sessionmaker
from service.store.migrate import upgrade


@pytest.fixture()
def sessions(database_url: str):
    engine = make_engine(database_url)
    upgrade(engine)
    try:
        yield make_sessionmaker(engine)
    finally:
        engine.dispose()


def new_job(sessions, *, kind: str = "match", files: dict[str, bytes] | None = None) -> str:
    with sessions() as s:
        return storage.create_job(
            session=s,
            spec=JobSpec(
                tenant="default",
                kind=kind,
                request={},
                topology_id=None,
                topology_version=None,
                part_id=None,
                measurement_id=None,
                files=files,
            ),
        ).id


def test_expired_lease_is_rerun_once_then_aborted(sessions) -> None:
    job_id = new_job(sessions)
    with sessions() as s:
        first = storage.claim_job(session=s, owner="a", lease_s=0.2)
        assert first is not None and first.id == job_id and first.attempts == 1
        assert storage.claim_job(session=s, owner="b", lease_s=0.2) is None  # still leased
    time.sleep(0.3)
    with sessions() as s:
        second = storage.claim_job(session=s, owner="b", lease_s=0.2)
        assert second is not None and second.attempts == 2
        # The first worker comes back too late: its result is refused.
        assert (
            storage.store_completed(
                session=s,
                job=first,
                owner="a",
                content={},
                started_at=first.started_at,
                finished_at=first.started_at,
            )
            is None
        )
    time.sleep(0.3)
    with sessions() as s:
        assert storage.claim_job(session=s, owner="c", lease_s=0.2) is None
        job = storage.get_job(session=s, tenant="default", job_id=job_id)
        assert job.state == "aborted" and "re-run once" in job.error["detail"]


def test_a_renewed_lease_keeps_the_job(sessions) -> None:
    new_job(sessions)
    with sessions() as s:
        job = storage.claim_job(session=s, owner="a", lease_s=0.3)
    for _ in range(3):
        time.sleep(0.15)
        with sessions() as s:
            assert storage.renew_lease(session=s, job_id=job.id, owner="a", lease_s=0.3)
    with sessions() as s:
        assert storage.claim_job(session=s, owner="b", lease_s=0.3) is None
        done = storage.store_completed(
            session=s,
            job=job,
            owner="a",
            content={"ok": True},
            started_at=job.started_at,
            finished_at=job.started_at,
        )
        assert done is not None
        assert storage.get_job(session=s, tenant="default", job_id=job.id).state == "completed"


def test_concurrent_workers_claim_each_job_once(sessions, database_url: str) -> None:
    if database_url.startswith("sqlite"):
        pytest.skip("SQLite is the embedded single-process store; claiming races need PostgreSQL")
    ids = {new_job(sessions) for _ in range(40)}
    claimed: Counter[str] = Counter()
    lock = threading.Lock()

    def worker(name: str) -> None:
        while True:
            with sessions() as s:
                job = storage.claim_job(session=s, owner=name, lease_s=60)
            if job is None:
                return
            with lock:
                claimed[job.id] += 1

    threads = [threading.Thread(target=worker, args=(f"w{i}",)) for i in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert set(claimed) == ids and set(claimed.values()) == {1}


def test_a_worker_gets_the_jobs_files_and_they_are_dropped_when_it_ends(
    sessions, monkeypatch: pytest.MonkeyPatch
) -> None:
    from service.jobs.pool import WORKS, WorkerPool

    seen: list[dict[str, bytes]] = []

    def echo(document, request, files):
        seen.append(files)
        return {"sizes": {k: len(v) for k, v in files.items()}}, b"\x89PNG overlay"

    monkeypatch.setitem(WORKS, "echo", echo)
    job_id = new_job(
        sessions, kind="echo", files={"image": b"\x00" * 1000, "disparity": b"\x01" * 10}
    )
    with sessions() as s:
        assert storage.job_files(session=s, job_id=job_id)["disparity"] == b"\x01" * 10
    pool = WorkerPool(sessions, workers=1, lease_s=30, documents=lambda job: {}, poll_s=0.05)
    pool.start()
    try:
        for _ in range(200):
            with sessions() as s:
                if (
                    storage.get_job(session=s, tenant="default", job_id=job_id).state
                    != "processing"
                ):
                    break
            time.sleep(0.05)
    finally:
        pool.stop()
    assert seen == [{"image": b"\x00" * 1000, "disparity": b"\x01" * 10}]
    with sessions() as s:
        done = storage.get_job(session=s, tenant="default", job_id=job_id)
        assert done.state == "completed"
        result = storage.get_result(session=s, tenant="default", result_id=done.result_id)
        assert result.content == {"sizes": {"image": 1000, "disparity": 10}}
        assert result.overlay_png == b"\x89PNG overlay"
        assert storage.job_files(session=s, job_id=job_id) == {}


def test_a_worker_that_lost_its_lease_leaves_the_files(sessions) -> None:
    job_id = new_job(sessions, kind="echo", files={"image": b"\x00"})
    with sessions() as s:
        first = storage.claim_job(session=s, owner="a", lease_s=0.1)
    time.sleep(0.2)
    with sessions() as s:
        second = storage.claim_job(session=s, owner="b", lease_s=30)
        assert first is not None and second is not None and second.id == job_id
        # the first worker fails late: its failure is not recorded, the input stays
        storage.finish_job(session=s, job_id=job_id, owner="a", state="failed", error={})
        assert storage.job_files(session=s, job_id=job_id) == {"image": b"\x00"}
        assert storage.get_job(session=s, tenant="default", job_id=job_id).state == "processing"
