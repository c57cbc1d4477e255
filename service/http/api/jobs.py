"""Jobs: the state of requested work (OPC 40100 states)."""

from __future__ import annotations

from fastapi import APIRouter

from schemas.service import JobPublic
from service.http.api.common import ERRORS, job_public
from service.http.deps import SessionDep, TenantDep
from service.store import storage

__all__ = ["router"]

router = APIRouter(prefix="/jobs", tags=["jobs"], responses=ERRORS)


@router.get("/{job_id}", response_model=JobPublic, summary="A job: state, state_code, result_id")
def get_job(job_id: str, session: SessionDep, tenant: TenantDep) -> JobPublic:
    return job_public(storage.get_job(session=session, tenant=tenant, job_id=job_id))
