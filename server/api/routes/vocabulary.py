"""/api/vocabulary: the shared names (variants, expert kinds, presets, suites, ...)."""

from __future__ import annotations

from fastapi import APIRouter

from cenav import vocabulary
from server.schemas import Vocabulary

router = APIRouter(prefix="/api", tags=["vocabulary"])


@router.get("/vocabulary", response_model=Vocabulary)
def get_vocabulary() -> Vocabulary:
    """Every name list of `cenav.vocabulary`; the request enums of the other routes are the same."""
    return Vocabulary(**vocabulary.as_dict())  # type: ignore[arg-type]
