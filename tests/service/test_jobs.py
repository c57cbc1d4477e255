"""Job claiming under leases, on SQLite and PostgreSQL: once, re-run once, then aborted.

A job runs once: two workers woken by one ``notify()`` both look for the oldest waiting
job, and the claim is one conditional update, so only one of them gets it — counted by
a side effect of running each job (a line the work appends to a file, in its child).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from service.jobs.pool import WORKS, WorkerPool
from service.store import storage
from service.store.db import JobSpec, make_engine, make_sessionmaker
from service.store.migrate import upgrade

JOBS = 200  # the double-claim tests: this many jobs, this many workers racing for them
WORKERS = 4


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


def echo(document, request, files):
    """A job kind's work (module level: it runs in a child process) that shows its input."""
    return {"files": {k: v.hex() for k, v in files.items()}}, b"\x89PNG overlay"


def test_a_worker_gets_the_jobs_files_and_they_are_dropped_when_it_ends(
    sessions, monkeypatch: pytest.MonkeyPatch
) -> None:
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
    with sessions() as s:
        done = storage.get_job(session=s, tenant="default", job_id=job_id)
        assert done.state == "completed"
        result = storage.get_result(session=s, tenant="default", result_id=done.result_id)
        assert result.content == {"files": {"image": "00" * 1000, "disparity": "01" * 10}}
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


def tally(document, request, files):
    """The work of a ``tally`` job: note that it ran (appending is atomic for one line)."""
    with open(request["log"], "a") as log:
        log.write(f"{request['n']}\n")
    return {"n": request["n"]}, None


def _queue(sessions, count: int, log: Path) -> set[str]:
    ids = set()
    with sessions() as s:
        for n in range(count):
            spec = JobSpec(tenant="default", kind="tally", request={"log": str(log), "n": n})
            ids.add(storage.create_job(session=s, spec=spec).id)
    return ids


def _wait_done(sessions, ids: set[str], timeout: float = 120) -> dict[str, str]:
    deadline = time.monotonic() + timeout  # only keeps a broken pool from hanging the suite
    while True:
        with sessions() as s:
            states = {i: storage.get_job(session=s, tenant="default", job_id=i).state for i in ids}
        if "processing" not in states.values() or time.monotonic() > deadline:
            return states
        time.sleep(0.1)


def test_four_claiming_threads_get_each_of_200_jobs_once(sessions, tmp_path: Path) -> None:
    ids = _queue(sessions, JOBS, tmp_path / "log")
    claimed: Counter[str] = Counter()
    lock = threading.Lock()
    start = threading.Barrier(WORKERS)

    def worker(name: str) -> None:
        start.wait()
        while True:
            with sessions() as s:
                job = storage.claim_job(session=s, owner=name, lease_s=60)
                if job is None:
                    return
                with lock:
                    claimed[job.id] += 1
                storage.store_completed(
                    session=s,
                    job=job,
                    owner=name,
                    content={},
                    started_at=job.started_at,
                    finished_at=job.started_at,
                )

    threads = [threading.Thread(target=worker, args=(f"w{i}",)) for i in range(WORKERS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert set(claimed) == ids
    assert set(claimed.values()) == {1}
    assert set(_wait_done(sessions, ids).values()) == {"completed"}


def test_a_pool_of_four_workers_runs_each_of_200_jobs_once(
    sessions, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(WORKS, "tally", tally)
    log = tmp_path / "log"
    log.touch()
    pool = WorkerPool(sessions, workers=WORKERS, lease_s=60, documents=lambda job: {})
    pool.start()
    try:
        ids = _queue(sessions, JOBS, log)
        pool.notify()  # wakes every idle worker at once: they race for each job
        states = _wait_done(sessions, ids)
    finally:
        pool.stop()
    assert set(states.values()) == {"completed"}
    runs = Counter(log.read_text().split())
    assert set(runs) == {str(n) for n in range(JOBS)}
    assert set(runs.values()) == {1}


def test_an_expired_lease_is_taken_over_without_a_wake_up(
    sessions, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Workers poll once per lease period at least, however long ``poll_s`` is."""
    monkeypatch.setitem(WORKS, "tally", tally)
    (job_id,) = _queue(sessions, 1, tmp_path / "log")
    with sessions() as s:  # a worker that died right after claiming it
        assert storage.claim_job(session=s, owner="dead", lease_s=0.5) is not None
    pool = WorkerPool(sessions, workers=1, lease_s=1, documents=lambda job: {}, poll_s=3600)
    pool.start()
    try:
        states = _wait_done(sessions, {job_id}, timeout=60)
    finally:
        pool.stop()
    assert states == {job_id: "completed"}
    assert (tmp_path / "log").read_text() == "0\n"
