"""/api/fish: register fish, list the fish due, body sizes."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Query, Request, Response
from sqlmodel import col, func, select

from controller.messages import BodySizeRecorded
from server.ids import FishId
from server.deps import AuthDep, SessionDep, commit_or_409
from server.errors import Conflict, NotFound
from server.models import BodySize, BodySizeCreate, BodySizePublic, Fish, FishCreate, FishPublic, FishUpdate, Trial
from server.scheduling import due_fish
from server.views import fish_public, fishes_public

router = APIRouter(prefix="/api/fish", tags=["fish"], dependencies=[AuthDep])


def get_fish_or_404(session, fish_id: int) -> Fish:
    fish = session.get(Fish, fish_id)
    if fish is None:
        raise NotFound(f"fish {fish_id} not found")
    return fish


def _tag_taken(session, tag: str, other_than: int | None = None) -> None:
    # tags are unique regardless of case: "g-001" is the fish "G-001"
    q = select(Fish).where(func.lower(Fish.tag) == tag.lower(), Fish.id != (other_than or 0))
    found = session.exec(q).first()
    if found is not None:
        same = "" if found.tag == tag else f" as {found.tag!r}; tags are compared regardless of case"
        raise Conflict(f"a fish with tag {tag!r} is already registered (fish {found.id}){same}")


@router.post("", response_model=FishPublic, status_code=201)
def register_fish(body: FishCreate, session: SessionDep):
    _tag_taken(session, body.tag)
    fish = Fish.model_validate(body)
    session.add(fish)
    commit_or_409(session, f"a fish with tag {body.tag!r} is already registered")
    session.refresh(fish)
    return fish_public(session, fish)


@router.get("", response_model=list[FishPublic])
async def list_fish(
    session: SessionDep,
    due: bool | None = Query(None, description="true: only fish due (never tested, not queued), oldest arrival first"),
):
    if due:
        rows = due_fish(session)
    else:
        rows = list(session.exec(select(Fish).order_by(col(Fish.id))))
        if due is False:
            due_ids = {f.id for f in due_fish(session)}
            rows = [f for f in rows if f.id not in due_ids]
    return fishes_public(session, rows)


@router.get("/{fish_id}", response_model=FishPublic)
async def get_fish(fish_id: FishId, session: SessionDep):
    return fish_public(session, get_fish_or_404(session, fish_id))


@router.patch("/{fish_id}", response_model=FishPublic)
def update_fish(fish_id: FishId, body: FishUpdate, session: SessionDep):
    fish = get_fish_or_404(session, fish_id)
    data = body.model_dump(exclude_unset=True)
    if "tag" in data:
        if data["tag"] is None:
            raise HTTPException(422, "tag: a fish needs a tag")
        _tag_taken(session, data["tag"], other_than=fish.id)
    fish.sqlmodel_update(data)
    session.add(fish)
    commit_or_409(session, f"a fish with tag {data.get('tag')!r} is already registered")
    session.refresh(fish)
    return fish_public(session, fish)


@router.delete("/{fish_id}", status_code=204)
def delete_fish(fish_id: FishId, session: SessionDep):
    fish = get_fish_or_404(session, fish_id)
    trial = session.exec(select(Trial).where(Trial.fish_id == fish.id).order_by(col(Trial.id))).first()
    if trial is not None:
        raise Conflict(f"fish {fish.id} ({fish.tag}) has trial {trial.id} ({trial.status}); "
                       "a fish with a trial is kept")
    for size in session.exec(select(BodySize).where(BodySize.fish_id == fish.id)):
        session.delete(size)
    session.delete(fish)
    session.commit()
    return Response(status_code=204)


@router.post("/{fish_id}/body-sizes", response_model=BodySizePublic, status_code=201)
def add_body_size(fish_id: FishId, body: BodySizeCreate, session: SessionDep, request: Request):
    fish = get_fish_or_404(session, fish_id)
    size = BodySize(fish_id=fish.id, standard_length_mm=body.standard_length_mm, notes=body.notes)
    session.add(size)
    session.commit()
    session.refresh(size)
    _publish_body_size(request, BodySizePublic.model_validate(size).model_dump(mode="json"), fish.tag)
    return size


def _publish_body_size(request: Request, size: dict, tag: str) -> None:
    """Every open page, whatever tank it follows, hears that the fish was measured (a ``body_size``
    message): the body-size question about it goes away in every tab."""
    tank = getattr(request.app.state, "tank", None)
    if tank is None:
        return
    tank.to_loop(tank.hub.publish_lab, BodySizeRecorded(tag, size).to_json())


@router.get("/{fish_id}/body-sizes", response_model=list[BodySizePublic])
async def list_body_sizes(fish_id: FishId, session: SessionDep):
    fish = get_fish_or_404(session, fish_id)
    return list(session.exec(
        select(BodySize).where(BodySize.fish_id == fish.id).order_by(col(BodySize.measured_at), col(BodySize.id))
    ))
