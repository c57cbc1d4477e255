"""Store and fetch designs, jobs and results. Every function takes its session.

Nothing acknowledged is lost: each function that changes state commits before
it returns, and callers answer the client only after that.
"""

from __future__ import annotations

import uuid
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import Text, cast, delete, func, or_, select, update
from sqlalchemy.orm import Session, defer

from schemas.errors import Conflict, NotFound
from service.store.db import (
    Job,
    JobFile,
    JobSpec,
    Result,
    Station,
    StationVersion,
    Topology,
    TopologyVersion,
    utcnow,
)

__all__ = [
    "claim_job",
    "create_job",
    "create_station",
    "create_topology",
    "delete_station",
    "delete_topology",
    "find_identical",
    "finish_job",
    "get_job",
    "get_result",
    "get_station_version",
    "get_topology",
    "get_version",
    "job_files",
    "list_results",
    "list_stations",
    "list_topologies",
    "new_id",
    "new_station_version",
    "new_version",
    "renew_lease",
    "resolve_version",
    "store_completed",
]


def new_id() -> str:
    return str(uuid.uuid4())


# --------------------------------------------------------------------------- #
# Designs


def create_topology(
    *,
    session: Session,
    tenant: str,
    name: str,
    document: dict[str, Any],
    source_format: str,
    warnings: list[str],
    summary: dict[str, Any],
    part_number: str | None = None,
    content_hash: str | None = None,
) -> TopologyVersion:
    topology = Topology(
        id=new_id(), tenant=tenant, name=name, part_number=part_number, latest_version=1
    )
    version = TopologyVersion(
        topology_id=topology.id,
        version=1,
        document=document,
        source_format=source_format,
        warnings=warnings,
        summary=summary,
        content_hash=content_hash,
    )
    session.add(topology)
    session.flush()
    session.add(version)
    session.commit()
    return version


def find_identical(
    *, session: Session, tenant: str, name: str, content_hash: str
) -> TopologyVersion | None:
    """The latest version of a live design called ``name`` whose content has this hash.

    What an upload of an already stored design answers instead of storing it again (the
    oldest such design, should concurrent uploads have stored two). Only latest versions
    count: an upload equal to an older version is what the design used to be, not what it is.
    """
    return session.scalars(
        select(TopologyVersion)
        .join(
            Topology,
            (TopologyVersion.topology_id == Topology.id)
            & (TopologyVersion.version == Topology.latest_version),
        )
        .where(
            Topology.tenant == tenant,
            Topology.name == name,
            Topology.deleted_at.is_(None),
            TopologyVersion.content_hash == content_hash,
        )
        .order_by(Topology.created_at, Topology.id)
        .limit(1)
    ).first()


def _visible(
    session: Session, model: type[Any], tenant: str, key: str, what: str, *, lock: bool = False
) -> Any:
    """A tenant's live (not deleted) row, or 404 — never 403, so ids leak nothing."""
    if lock:
        row = session.execute(
            select(model).where(model.id == key).with_for_update()
        ).scalar_one_or_none()
    else:
        row = session.get(model, key)
    if row is None or row.tenant != tenant or row.deleted_at is not None:
        raise NotFound(f"no {what} {key!r}", field="id", location="path")
    return row


def get_topology(*, session: Session, tenant: str, topology_id: str) -> Topology:
    return _visible(session, Topology, tenant, topology_id, "design")


def get_version(
    *, session: Session, tenant: str, topology_id: str, version: int | None = None
) -> tuple[Topology, TopologyVersion]:
    """A version (the latest by default) of a design the tenant may see; one query."""
    number = Topology.latest_version if version is None else version
    found = session.execute(
        select(Topology, TopologyVersion)
        .outerjoin(
            TopologyVersion,
            (TopologyVersion.topology_id == Topology.id) & (TopologyVersion.version == number),
        )
        .where(Topology.id == topology_id)
    ).first()
    if found is None or found[0].tenant != tenant or found[0].deleted_at is not None:
        raise NotFound(f"no design {topology_id!r}", field="id", location="path")
    topology, row = found
    if row is None:
        raise NotFound(
            f"design {topology_id!r} has no version {version} (latest: {topology.latest_version})",
            field="version",
            location="query",
        )
    return topology, row


def document_text(*, session: Session, topology_id: str, version: int) -> str:
    """A stored version's document as its JSON text, undecoded (for a child process to read)."""
    text = session.scalar(
        select(cast(TopologyVersion.document, Text)).where(
            TopologyVersion.topology_id == topology_id, TopologyVersion.version == version
        )
    )
    if text is None:
        raise NotFound(f"design {topology_id!r} has no version {version}", field="version")
    return text


def resolve_version(
    *, session: Session, tenant: str, topology_id: str, version: int | None = None
) -> int:
    """Which version a request means, checking the tenant may see it: one light query.

    For hot paths that cache per (id, version) and need the row only on a miss.
    """
    number = Topology.latest_version if version is None else version
    found = session.execute(
        select(
            Topology.tenant, Topology.deleted_at, Topology.latest_version, TopologyVersion.version
        )
        .select_from(Topology)
        .outerjoin(
            TopologyVersion,
            (TopologyVersion.topology_id == Topology.id) & (TopologyVersion.version == number),
        )
        .where(Topology.id == topology_id)
    ).first()
    if found is None or found.tenant != tenant or found.deleted_at is not None:
        raise NotFound(f"no design {topology_id!r}", field="id", location="path")
    if found.version is None:
        raise NotFound(
            f"design {topology_id!r} has no version {version} (latest: {found.latest_version})",
            field="version",
            location="query",
        )
    return int(found.version)


def new_version(
    *,
    session: Session,
    tenant: str,
    topology_id: str,
    name: str,
    document: dict[str, Any],
    source_format: str,
    warnings: list[str],
    summary: dict[str, Any],
    part_number: str | None = None,
    content_hash: str | None = None,
) -> tuple[TopologyVersion, bool]:
    """Add an immutable version (row-locked on PostgreSQL so versions never collide).

    Returns the version and whether it is new: content equal to the latest version's
    (``content_hash``) stores nothing and answers the latest version.
    """
    topology = _visible(session, Topology, tenant, topology_id, "design", lock=True)
    if content_hash is not None:
        latest = session.get(TopologyVersion, (topology_id, topology.latest_version))
        if latest is not None and latest.content_hash == content_hash:
            session.commit()  # releases the row lock
            return latest, False
    topology.latest_version += 1
    topology.name = name
    topology.part_number = part_number
    row = TopologyVersion(
        topology_id=topology_id,
        version=topology.latest_version,
        document=document,
        source_format=source_format,
        warnings=warnings,
        summary=summary,
        content_hash=content_hash,
    )
    session.add(row)
    session.commit()
    return row, True


def _list_latest(
    session: Session,
    head: type[Any],
    version: type[Any],
    key: Any,
    *,
    tenant: str,
    limit: int,
    offset: int,
    where: tuple[Any, ...] = (),
) -> tuple[int, list[tuple[Any, Any]]]:
    """A page of a tenant's live versioned objects with their latest versions.

    ``where``: further conditions on the head row (``count`` counts only what meets them).
    """
    visible = (head.tenant == tenant) & head.deleted_at.is_(None)
    for condition in where:
        visible = visible & condition
    count = session.scalar(select(func.count()).select_from(head).where(visible)) or 0
    rows = session.execute(
        select(head, version)
        .join(version, (key == head.id) & (version.version == head.latest_version))
        .where(visible)
        .order_by(head.created_at, head.id)
        .limit(limit)
        .offset(offset)
    ).all()
    return count, [(h, v) for h, v in rows]


def _delete_versioned(
    session: Session, row: Any, version: type[Any], key: Any, *, used: int
) -> None:
    """Delete an object and its versions; one still ``used`` is only hidden, with force."""
    if used:
        row.deleted_at = utcnow()
    else:
        session.query(version).filter(key == row.id).delete()
        session.delete(row)
    session.commit()


def _uses(session: Session, result_column: Any, job_column: Any, key: str) -> int:
    """Results that refer to ``key``, plus jobs still running on it."""
    results = session.scalar(select(func.count()).select_from(Result).where(result_column == key))
    running = session.scalar(
        select(func.count()).select_from(Job).where(job_column == key, Job.state == "processing")
    )
    return (results or 0) + (running or 0)


def _refuse_in_use(used: int, force: bool, what: str, key: str) -> None:
    if used and not force:
        raise Conflict(
            f"{what} {key!r} is used by {used} result(s) or running job(s); delete with "
            "force=true to hide it (it is kept for those results)",
            field="id",
            location="path",
        )


def list_topologies(
    *,
    session: Session,
    tenant: str,
    limit: int,
    offset: int,
    name: str | None = None,
    part_number: str | None = None,
) -> tuple[int, list[tuple[Topology, TopologyVersion]]]:
    """A page of designs, optionally only those of this exact ``name`` and/or ``part_number``."""
    where = []
    if name is not None:
        where.append(Topology.name == name)
    if part_number is not None:
        where.append(Topology.part_number == part_number)
    return _list_latest(
        session,
        Topology,
        TopologyVersion,
        TopologyVersion.topology_id,
        tenant=tenant,
        limit=limit,
        offset=offset,
        where=tuple(where),
    )


def delete_topology(*, session: Session, tenant: str, topology_id: str, force: bool) -> None:
    """Delete a design; one that results refer to is only hidden, and only with ``force``."""
    topology = get_topology(session=session, tenant=tenant, topology_id=topology_id)
    used = _uses(session, Result.topology_id, Job.topology_id, topology_id)
    _refuse_in_use(used, force, "design", topology_id)
    _delete_versioned(session, topology, TopologyVersion, TopologyVersion.topology_id, used=used)


# --------------------------------------------------------------------------- #
# Jobs and results


def create_job(
    *, session: Session, spec: JobSpec, owner: str | None = None, lease_s: float = 0.0
) -> Job:
    """Commit a new job; with ``owner`` it is created already claimed (a synchronous
    request runs it itself, and a worker takes over only if that lease runs out).

    ``spec.files`` (uploads the work needs) are committed with the job, so no worker can
    claim a job whose input is not there yet.
    """
    now = utcnow()
    job = Job(
        id=new_id(),
        tenant=spec.tenant,
        kind=spec.kind,
        state="processing",
        request=spec.request,
        topology_id=spec.topology_id,
        topology_version=spec.topology_version,
        part_id=spec.part_id,
        measurement_id=spec.measurement_id,
        station_id=spec.station_id,
        station_version=spec.station_version,
        attempts=0 if owner is None else 1,
        lease_owner=owner,
        lease_expires_at=None if owner is None else now + timedelta(seconds=lease_s),
        request_id=spec.request_id,
        started_at=None if owner is None else now,
        created_at=now,
    )
    session.add(job)
    session.flush()  # the job row first: its files refer to it
    for name, data in (spec.files or {}).items():
        session.add(JobFile(job_id=job.id, name=name, data=data))
    session.commit()
    return job


def job_files(*, session: Session, job_id: str) -> dict[str, bytes]:
    """The input files a job was created with (empty once it has finished)."""
    rows = session.execute(select(JobFile.name, JobFile.data).where(JobFile.job_id == job_id))
    return {name: data for name, data in rows}


def _drop_files(session: Session, job_id: str) -> None:
    session.execute(delete(JobFile).where(JobFile.job_id == job_id))


def get_job(*, session: Session, tenant: str, job_id: str) -> Job:
    """A tenant's job, without its stored request (a large graph: decoding it on every poll
    held the interpreter; the answer never shows it)."""
    job = session.get(Job, job_id, options=[defer(Job.request, raiseload=True)])
    if job is None or job.tenant != tenant:
        raise NotFound(f"no job {job_id!r}", field="id", location="path")
    return job


def claim_job(*, session: Session, owner: str, lease_s: float, max_attempts: int = 2) -> Job | None:
    """Claim the oldest waiting job (or one whose lease expired) for ``owner``.

    The claim is one conditional ``UPDATE … WHERE id = (SELECT … LIMIT 1) AND <still
    claimable> RETURNING``, the first statement of its transaction (after a read, in a
    transaction of its own, that finds something to claim): on SQLite (one writer
    at a time) a second worker's update sees the first one's claim and takes the next
    job; on PostgreSQL the sub-select holds ``FOR UPDATE SKIP LOCKED``, so concurrent
    workers of several replicas pass over each other's rows. Either way no two workers
    claim one job. Jobs already claimed ``max_attempts`` times (their workers died) are
    marked ``aborted`` with the reason instead.
    """
    now = utcnow()
    claimable = (Job.state == "processing") & or_(
        Job.lease_expires_at.is_(None), Job.lease_expires_at < now
    )
    # An idle worker polls: a read says whether there is anything to claim, so an idle
    # service writes nothing. The read runs on a connection of its own, outside the
    # claim's transaction (on SQLite a read transaction upgraded to a write one can fail
    # at once, busy timeout or not).
    with session.get_bind().connect() as connection:
        waiting = connection.scalar(select(Job.id).where(claimable).limit(1))
    if waiting is None:
        return None
    aborted = session.scalars(
        update(Job)
        .where(claimable, Job.attempts >= max_attempts)
        .values(
            state="aborted",
            finished_at=now,
            lease_owner=None,
            error={
                "type": "about:blank",
                "title": "Job aborted",
                "status": 500,
                "detail": f"the worker running this job stopped {max_attempts} times "
                "(its lease expired); it was re-run once and is not tried again",
            },
        )
        .returning(Job.id)
        .execution_options(synchronize_session=False)
    ).all()
    if aborted:
        session.execute(delete(JobFile).where(JobFile.job_id.in_(aborted)))
    ready = claimable & (Job.attempts < max_attempts)
    oldest = (
        select(Job.id)
        .where(ready)
        .order_by(Job.created_at, Job.id)
        .limit(1)
        .with_for_update(skip_locked=True)
        .scalar_subquery()
    )
    job = session.scalars(
        update(Job)
        .where(Job.id == oldest, ready)
        .values(
            attempts=Job.attempts + 1,
            lease_owner=owner,
            lease_expires_at=now + timedelta(seconds=lease_s),
            started_at=func.coalesce(Job.started_at, now),
        )
        .returning(Job)
        .execution_options(synchronize_session=False, populate_existing=True)
    ).one_or_none()
    session.commit()
    return job


def renew_lease(*, session: Session, job_id: str, owner: str, lease_s: float) -> bool:
    """Extend ``owner``'s lease; false if the job is no longer theirs."""
    done = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.lease_owner == owner, Job.state == "processing")
        .values(lease_expires_at=utcnow() + timedelta(seconds=lease_s))
    )
    session.commit()
    return bool(done.rowcount)


def store_completed(
    *,
    session: Session,
    job: Job,
    owner: str | None,
    content: dict[str, Any],
    started_at: datetime,
    finished_at: datetime,
    overlay_png: bytes | None = None,
) -> Result | None:
    """Store the result and complete the job, atomically, if ``owner`` still holds it.

    ``owner`` None: a synchronous request that created the job itself.
    Returns None when the lease was lost (another worker took the job over).
    """
    result = Result(
        id=new_id(),
        tenant=job.tenant,
        job_id=job.id,
        kind=job.kind,
        state="completed",
        topology_id=job.topology_id,
        topology_version=job.topology_version,
        part_id=job.part_id,
        measurement_id=job.measurement_id,
        station_id=job.station_id,
        station_version=job.station_version,
        content=content,
        overlay_png=overlay_png,
        started_at=started_at,
        finished_at=finished_at,
    )
    condition = [Job.id == job.id, Job.state == "processing"]
    if owner is not None:
        condition.append(Job.lease_owner == owner)
    done = session.execute(
        update(Job)
        .where(*condition)
        .values(
            state="completed",
            result_id=result.id,
            finished_at=finished_at,
            lease_owner=None,
            lease_expires_at=None,
        )
    )
    if not done.rowcount:
        session.rollback()
        return None
    session.add(result)
    _drop_files(session, job.id)
    session.commit()
    return result


def finish_job(
    *, session: Session, job_id: str, owner: str | None, state: str, error: dict[str, Any]
) -> None:
    """Mark a job failed (or aborted) with a problem body, if ``owner`` still holds it."""
    condition = [Job.id == job_id, Job.state == "processing"]
    if owner is not None:
        condition.append(Job.lease_owner == owner)
    done = session.execute(
        update(Job)
        .where(*condition)
        .values(state=state, error=error, finished_at=utcnow(), lease_owner=None)
    )
    if done.rowcount:  # a worker that lost its lease leaves the files to the one that has it
        _drop_files(session, job_id)
    session.commit()


def get_result(*, session: Session, tenant: str, result_id: str) -> Result:
    result = session.get(Result, result_id)
    if result is None or result.tenant != tenant:
        raise NotFound(f"no result {result_id!r}", field="id", location="path")
    return result


def list_results(
    *,
    session: Session,
    tenant: str,
    part_id: str | None,
    topology_id: str | None,
    limit: int,
    offset: int,
) -> tuple[int, list[Result]]:
    conditions = [Result.tenant == tenant]
    if part_id is not None:
        conditions.append(Result.part_id == part_id)
    if topology_id is not None:
        conditions.append(Result.topology_id == topology_id)
    count = session.scalar(select(func.count()).select_from(Result).where(*conditions)) or 0
    rows = session.scalars(
        select(Result)
        .where(*conditions)
        .order_by(Result.created_at, Result.id)
        .limit(limit)
        .offset(offset)
    ).all()
    return count, list(rows)


# --------------------------------------------------------------------------- #
# Stations


def create_station(
    *,
    session: Session,
    tenant: str,
    name: str,
    calibration: dict[str, Any],
    mask_source: str,
    background_png: bytes | None,
) -> tuple[Station, StationVersion]:
    station = Station(id=new_id(), tenant=tenant, name=name, latest_version=1)
    version = StationVersion(
        station_id=station.id,
        version=1,
        calibration=calibration,
        mask_source=mask_source,
        background_png=background_png,
    )
    session.add(station)
    session.flush()
    session.add(version)
    session.commit()
    return station, version


def get_station_version(
    *, session: Session, tenant: str, station_id: str, version: int | None = None
) -> tuple[Station, StationVersion]:
    station = _visible(session, Station, tenant, station_id, "station")
    number = station.latest_version if version is None else version
    row = session.get(StationVersion, (station_id, number))
    if row is None:
        raise NotFound(
            f"station {station_id!r} has no version {number} (latest: {station.latest_version})",
            field="version",
            location="query",
        )
    return station, row


def new_station_version(
    *,
    session: Session,
    tenant: str,
    station_id: str,
    name: str,
    calibration: dict[str, Any],
    mask_source: str,
    background_png: bytes | None,
) -> tuple[Station, StationVersion]:
    station = _visible(session, Station, tenant, station_id, "station", lock=True)
    station.latest_version += 1
    station.name = name
    row = StationVersion(
        station_id=station_id,
        version=station.latest_version,
        calibration=calibration,
        mask_source=mask_source,
        background_png=background_png,
    )
    session.add(row)
    session.commit()
    return station, row


def list_stations(
    *, session: Session, tenant: str, limit: int, offset: int
) -> tuple[int, list[tuple[Station, StationVersion]]]:
    return _list_latest(
        session,
        Station,
        StationVersion,
        StationVersion.station_id,
        tenant=tenant,
        limit=limit,
        offset=offset,
    )


def delete_station(*, session: Session, tenant: str, station_id: str, force: bool) -> None:
    """Delete a station; one that results refer to is only hidden, and only with ``force``."""
    station = _visible(session, Station, tenant, station_id, "station")
    used = _uses(session, Result.station_id, Job.station_id, station_id)
    _refuse_in_use(used, force, "station", station_id)
    _delete_versioned(session, station, StationVersion, StationVersion.station_id, used=used)
