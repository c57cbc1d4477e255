"""Settings of a Loom deployment, from ``LOOM_*`` environment variables."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "get_settings"]


class Settings(BaseSettings):
    """One place for every knob; each field is ``LOOM_<NAME>`` in the environment."""

    model_config = SettingsConfigDict(env_prefix="LOOM_", extra="ignore")

    database_url: str | None = Field(
        default=None,
        description="SQLAlchemy URL; default: the SQLite file loom.db in LOOM_DATA_DIR",
    )
    data_dir: Path = Field(
        default=Path("./loom-data"), description="Where the embedded SQLite database lives"
    )
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
    workers: int = Field(default=2, ge=1, le=64, description="Job worker threads per process")
    max_upload_mb: float = Field(default=64, gt=0, description="Largest request body, MiB")
    request_timeout_s: float = Field(
        default=30, gt=0, description="Longest a synchronous request may wait for its work"
    )
    async_threshold: int = Field(
        default=5000,
        ge=0,
        description="Segments (design + observed) above which a match runs as a job (202)",
    )
    job_lease_s: float = Field(
        default=30, gt=0, description="A worker's claim on a job; renewed while it runs"
    )
    job_timeout_s: float = Field(
        default=300, gt=0, description="Longest one job's work may run in its child process"
    )
    job_memory_mb: int = Field(
        default=4096,
        ge=256,
        description="Address space of one job's child process, MiB (an RLIMIT_AS limit)",
    )
    max_pixels: int = Field(
        default=40_000_000,
        ge=1,
        description="Largest image (width x height) accepted, checked from its header",
    )
    max_segments: int = Field(
        default=20_000, ge=1, description="Largest design or observed graph accepted for matching"
    )
    length_tolerance_rel: float = Field(
        default=0.01,
        ge=0,
        le=1,
        description="Manufacturing tolerance of a design length, relative: what a match's "
        "per-segment `sure` and `verdict` allow a built length to deviate by",
    )
    segmenter_threads: int | None = Field(
        default=None,
        ge=1,
        le=256,
        description="Threads of one cable-segmenter run (mask_source=model, loom eval --mask "
        "model); unset: onnxruntime's default (every core)",
    )
    api_keys: str | None = Field(
        default=None,
        description="tenant:key,tenant:key or @/path/to/file; unset: no keys, one tenant",
        repr=False,
    )
    log_level: str = Field(default="INFO", description="Level of Loom's JSON logs")
    data: Path = Field(
        default=Path("../shared/data"), description="Public data sets (tests, benchmarks)"
    )
    xsd_dir: Path | None = Field(
        default=None,
        description="Folder of KBL/VEC XSDs to validate against; default LOOM_DATA/harness/xsd",
    )

    @field_validator("database_url")
    @classmethod
    def _normalise_database_url(cls, value: str | None) -> str | None:
        if value is None:
            return None
        for prefix in ("postgres://", "postgresql://"):
            if value.startswith(prefix):
                return "postgresql+psycopg://" + value.removeprefix(prefix)
        return value

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * 1024 * 1024)

    def resolved_database_url(self) -> str:
        """The URL to connect to (the embedded SQLite file unless one is set)."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'loom.db').resolve()}"

    def resolved_xsd_dir(self) -> Path | None:
        """The XSD folder to use, or ``None`` where none is available."""
        if self.xsd_dir is not None:
            return self.xsd_dir
        default = self.data / "harness" / "xsd"
        return default if default.is_dir() else None


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
