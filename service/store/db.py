"""Tables of Loom's store and the engine that reaches them (SQLite or PostgreSQL).

Designs are *recipes* with immutable versions; a match request is a *job*; its
outcome is a *result* that names the job, the design version, the caller's
``part_id`` and ``measurement_id`` (OPC 40100 Machine Vision's model).
:class:`JobSpec` is what a new job row is made of, so that creating one names each
column once instead of passing a dozen keywords along.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    DateTime,
    Engine,
    ForeignKeyConstraint,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    create_engine,
    event,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, sessionmaker
from sqlalchemy.types import TypeDecorator

__all__ = [
    "Base",
    "EncodedJSON",
    "Job",
    "JobFile",
    "JobSpec",
    "Result",
    "Station",
    "StationVersion",
    "Topology",
    "TopologyVersion",
    "make_engine",
    "make_sessionmaker",
    "utcnow",
]


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """Timezone-aware UTC on every backend (SQLite stores naive values)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            raise ValueError("naive datetime given to the store")
        return value

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value


class Base(DeclarativeBase):
    pass


class _VersionedHead:
    """Columns of an object whose content lives in immutable numbered versions."""

    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    tenant: Mapped[str] = mapped_column(String(100), default="default", index=True)
    name: Mapped[str] = mapped_column(String(500))
    latest_version: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    deleted_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class Topology(_VersionedHead, Base):
    """A design (recipe); its content lives in immutable versions.

    ``name`` and ``part_number`` are the latest version's, indexed per tenant: an MES looks a
    design up by them (``GET /v1/topologies?name=…&part_number=…``).
    """

    __tablename__ = "topologies"

    part_number: Mapped[str | None] = mapped_column(String(256), nullable=True)

    __table_args__ = (
        Index("ix_topologies_tenant_name", "tenant", "name"),
        Index("ix_topologies_tenant_part_number", "tenant", "part_number"),
    )


class TopologyVersion(Base):
    """One immutable version of a design, in Loom JSON (metres)."""

    __tablename__ = "topology_versions"

    topology_id: Mapped[str] = mapped_column(String(36), primary_key=True)
    version: Mapped[int] = mapped_column(Integer, primary_key=True)
    # Deferred: most reads (uniqueness from the cache, listings) never need the document.
    document: Mapped[dict[str, Any]] = mapped_column(JSON, deferred=True)
    source_format: Mapped[str] = mapped_column(String(20))
    warnings: Mapped[list[str]] = mapped_column(JSON)
    summary: Mapped[dict[str, Any]] = mapped_column(JSON)
    # SHA-256 of the stored document's canonical JSON: an upload of the same content answers
    # this version instead of storing another (null for versions stored before migration 0005).
    content_hash: Mapped[str | None] = mapped_column(String(64), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    __table_args__ = (ForeignKeyConstraint(["topology_id"], ["topologies.id"]),)


class Station(_VersionedHead, Base):
    """A fixed camera station; its calibration and background live in versions."""

    __tablename__ = "stations"


class StationVersion(Base):
    """One immutable version of a station."""

    __tablename__ = "station_versions"

    station_id: Mapped[str] = mapped_column(String(36), primary_key=True)
    version: Mapped[int] = mapped_column(Integer, primary_key=True)
    calibration: Mapped[dict[str, Any]] = mapped_column(JSON)
    mask_source: Mapped[str] = mapped_column(String(20))
    background_png: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)

    __table_args__ = (ForeignKeyConstraint(["station_id"], ["stations.id"]),)


class Job(Base):
    """A unit of requested work; claimed by one worker at a time under a lease."""

    __tablename__ = "jobs"

    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    tenant: Mapped[str] = mapped_column(String(100), default="default", index=True)
    kind: Mapped[str] = mapped_column(String(20))
    state: Mapped[str] = mapped_column(String(20), index=True)
    topology_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    topology_version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    part_id: Mapped[str | None] = mapped_column(String(200), nullable=True)
    measurement_id: Mapped[str | None] = mapped_column(String(200), nullable=True)
    station_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    station_version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    request: Mapped[dict[str, Any]] = mapped_column(JSON)
    result_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    error: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    lease_owner: Mapped[str | None] = mapped_column(String(100), nullable=True)
    lease_expires_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    request_id: Mapped[str | None] = mapped_column(String(128), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)

    __table_args__ = (Index("ix_jobs_claim", "state", "lease_expires_at", "created_at"),)


@dataclass(frozen=True, slots=True)
class JobSpec:
    """A job to create: what it is, the request its work reads, and what its result will name.

    The lease (who runs it, for how long) is not part of it: see
    :func:`service.store.storage.create_job`.
    """

    tenant: str  # whose job (and result) it is
    kind: str  # which work runs it (``service.jobs.pool.WORKS``)
    request: dict[str, Any]  # the stored request (JSON): a job request's ``to_json()``
    topology_id: str | None = None  # the design matched against, if any
    topology_version: int | None = None  # and its version
    part_id: str | None = None  # the caller's part, recorded on the result
    measurement_id: str | None = None  # the caller's measurement, recorded on the result
    station_id: str | None = None  # the camera station named, if any
    station_version: int | None = None  # and its version
    files: dict[str, bytes] | None = None  # uploads the work needs, kept until the job ends
    request_id: str | None = None  # the request that created it (in its logs and errors)


class JobFile(Base):
    """An input file of a queued job (an image, a disparity map, a pose file).

    A worker may run the job in another process, so what the request uploaded is
    kept beside the job until the job finishes; then it is deleted (the result
    keeps what the work computed, not the uploads).
    """

    __tablename__ = "job_files"

    job_id: Mapped[str] = mapped_column(String(36), primary_key=True)
    name: Mapped[str] = mapped_column(String(200), primary_key=True)
    data: Mapped[bytes] = mapped_column(LargeBinary)

    __table_args__ = (ForeignKeyConstraint(["job_id"], ["jobs.id"], ondelete="CASCADE"),)


class Result(Base):
    """The outcome of a job, kept for traceability."""

    __tablename__ = "results"

    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    tenant: Mapped[str] = mapped_column(String(100), default="default", index=True)
    job_id: Mapped[str] = mapped_column(String(36), index=True)
    kind: Mapped[str] = mapped_column(String(20))
    state: Mapped[str] = mapped_column(String(20))
    topology_id: Mapped[str | None] = mapped_column(String(36), nullable=True, index=True)
    topology_version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    part_id: Mapped[str | None] = mapped_column(String(200), nullable=True, index=True)
    measurement_id: Mapped[str | None] = mapped_column(String(200), nullable=True)
    station_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    station_version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    content: Mapped[dict[str, Any]] = mapped_column(JSON)
    overlay_png: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    started_at: Mapped[datetime] = mapped_column(UTCDateTime())
    finished_at: Mapped[datetime] = mapped_column(UTCDateTime())
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    note: Mapped[str | None] = mapped_column(Text, nullable=True)


class EncodedJSON(str):
    """JSON text encoded elsewhere (in a job's child process): a JSON column stores it as is.

    Encoding a large result in the service process holds the interpreter for hundreds of
    milliseconds in one call (nothing else answers meanwhile); the child encodes it instead.
    """


def _json_text(value: Any) -> str:
    """The engines' JSON serializer: :class:`EncodedJSON` passes through, the rest is dumped."""
    return str.__str__(value) if isinstance(value, EncodedJSON) else json.dumps(value)


def make_engine(url: str) -> Engine:
    """An engine for ``url``; SQLite gets WAL, foreign keys and a busy timeout."""
    if url.startswith("sqlite"):
        engine = create_engine(
            url,
            connect_args={"check_same_thread": False, "timeout": 30},
            pool_size=20,
            max_overflow=20,
            json_serializer=_json_text,
        )

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_connection: Any, _record: Any) -> None:
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA busy_timeout=30000")
            cursor.close()

        return engine
    # No pre-ping: it would double the round trips of every request; a dropped
    # connection fails one request, and the pool then replaces it.
    return create_engine(
        url, pool_size=20, max_overflow=20, pool_recycle=1800, json_serializer=_json_text
    )


def make_sessionmaker(engine: Engine) -> sessionmaker:
    return sessionmaker(engine, expire_on_commit=False)
