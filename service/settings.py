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

    database_url: str = Field(
        default="sqlite:///./loom.db",
        description="SQLAlchemy URL; the embedded default is a SQLite file",
    )
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
    data: Path = Field(
        default=Path("../shared/data"), description="Public data sets (tests, benchmarks)"
    )
    xsd_dir: Path | None = Field(
        default=None,
        description="Folder of KBL/VEC XSDs to validate against; default LOOM_DATA/harness/xsd",
    )
    max_upload_bytes: int = Field(default=64 * 1024 * 1024, ge=1024)

    @field_validator("database_url")
    @classmethod
    def _normalise_database_url(cls, value: str) -> str:
        if value.startswith("postgres://"):
            return "postgresql+psycopg://" + value.removeprefix("postgres://")
        if value.startswith("postgresql://"):
            return "postgresql+psycopg://" + value.removeprefix("postgresql://")
        return value

    def resolved_xsd_dir(self) -> Path | None:
        """The XSD folder to use, or ``None`` where none is available."""
        if self.xsd_dir is not None:
            return self.xsd_dir
        default = self.data / "harness" / "xsd"
        return default if default.is_dir() else None


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
