"""GET /api/meta: the names the panel shows (modes, statuses, prompts, stages, phases, trace fields) and
the tank's geometry, each from the one place it is defined (server/vocabulary.py)."""

from __future__ import annotations

from fastapi import APIRouter

from server.deps import TankDep
from server.vocabulary import vocabulary

router = APIRouter(tags=["meta"])


@router.get("/api/meta")
async def meta(tank: TankDep):
    return vocabulary(tank.cfg)
