"""/api/experts: trained stage-1 models."""

from __future__ import annotations

import datetime as dt

from fastapi import APIRouter

from server.api.deps import StoreDep
from server.schemas import ExpertList, ExpertPublic

router = APIRouter(prefix="/api/experts", tags=["experts"])


@router.get("", response_model=ExpertList)
def list_experts(store: StoreDep) -> ExpertList:
    """Experts produced by pretrain jobs, newest first."""
    items = []
    for e in store.list_experts():
        created = e.created_at if e.created_at.tzinfo else e.created_at.replace(tzinfo=dt.UTC)
        items.append(ExpertPublic(id=e.id, kind=e.kind, job_id=e.job_id, path=e.path,
                                  created_at=created, metrics=e.metrics or {}))
    return ExpertList(items=items)
