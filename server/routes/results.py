"""/api/experiments/{id}/results, /figures/{name}.svg|png, /trials.csv, /archive: an experiment's answer
(docs/api.md). Computed by controller.analysis (the code `tankside stats` uses) from the stored trials
and their tracks, cached per experiment (server/experiment_results.py)."""

from __future__ import annotations

import json
import os
import tempfile
import zipfile

from fastapi import APIRouter, FastAPI, HTTPException, Query, Request
from fastapi.responses import FileResponse, Response
from starlette.background import BackgroundTask

from controller.analysis.export import report_html, trials_csv
from controller.analysis.figures import FIGURES, render, used_records
from controller.analysis.results import DEFAULT_INCLUDE, check_include
from controller.config import TanksideConfig
from server.ids import ExperimentId
from server.deps import AuthDep, SessionDep
from server.experiment_results import (
    ReferenceMissing,
    ResultsCache,
    modes_of,
    record_trial_values,
    reference_values,
)
from server.models import Experiment

router = APIRouter(prefix="/api/experiments", tags=["results"], dependencies=[AuthDep])
FORMATS = {"svg": "image/svg+xml", "png": "image/png"}


def install(app: FastAPI, cfg: TanksideConfig) -> None:
    """Add the routes and the results cache; the cache follows the end of every trial on the live stream."""
    cache = ResultsCache(cfg, app.state.settings.data_dir)
    cache.get_engine = lambda: getattr(app.state, "engine", None)  # set by the lifespan
    app.state.results = cache
    app.state.hub.trial_subscribers.append(cache.trial_changed)
    app.include_router(router)


def _cache(request: Request) -> ResultsCache:
    return request.app.state.results


def _experiment(session, experiment_id: int) -> Experiment:
    exp = session.get(Experiment, experiment_id)
    if exp is None:
        raise HTTPException(404, f"experiment {experiment_id} not found")
    return exp


def _include(text: str | None) -> tuple[str, ...]:
    if text is None:
        return DEFAULT_INCLUDE
    try:
        return check_include(text.split(","))
    except ValueError as err:
        raise HTTPException(422, str(err)) from None


_STATUS = "(completed|stopped|interrupted)"
IncludeQuery = Query(None, description="statuses to analyse, comma-separated: completed, stopped, interrupted "
                                       "(default completed,stopped; aborted trials never)",
                     # in the API document; checked by _include, whose message says why (aborted trials ...)
                     json_schema_extra={"pattern": f"^{_STATUS}(,{_STATUS})*$"})


def _results(request: Request, session, experiment_id: int, include: str | None):
    exp = _experiment(session, experiment_id)
    inc = _include(include)
    fp, records, res = _cache(request).get(session, exp, inc)
    return exp, inc, fp, records, res


def _links(exp: Experiment, inc: tuple[str, ...]) -> dict:
    q = "" if inc == DEFAULT_INCLUDE else "?include=" + ",".join(inc)
    base = f"/api/experiments/{exp.id}"
    return {"figures": {n: f"{base}/figures/{n}.svg{q}" for n in FIGURES},
            "csv": f"{base}/trials.csv{q}", "archive": f"{base}/archive{q}"}


def results_document(exp: Experiment, inc: tuple[str, ...], res: dict) -> dict:
    return {"experiment": {"id": exp.id, "name": exp.name, "kind": exp.kind, "control_mode": exp.control_mode,
                           "reference_experiment_id": exp.reference_experiment_id},
            **res, "links": _links(exp, inc)}


@router.get("/{experiment_id}/results")
def get_results(experiment_id: ExperimentId, request: Request, session: SessionDep, include: str | None = IncludeQuery):
    """The experiment's results: N per mode, one row per trial, the paper's comparisons, t per approach
    index, the body-size t-test, the pooled figures; the trials left out and why."""
    exp, inc, _fp, _records, res = _results(request, session, experiment_id, include)
    return results_document(exp, inc, res)


def _reference(request: Request, session, exp: Experiment, cache: ResultsCache) -> list[float]:
    """The distribution the carefulness figure compares against: the reference experiment's, else the configured one."""
    if exp.reference_experiment_id is not None:
        ref = session.get(Experiment, exp.reference_experiment_id)
        if ref is not None:
            dist = cache.get(session, ref, DEFAULT_INCLUDE)[2].get("reference_distribution")
            if dist:
                return dist
    return list(cache.cfg.carefulness.reference_distribution)


def figure_bytes(request: Request, session, exp: Experiment, inc, fp, records, res, name: str, fmt: str) -> bytes:
    """A figure, rendered once per state of the trials it draws: a figure reads only the trials the results
    used and what the results computed from them. So two ``include`` values that select the same trials (say,
    "completed,interrupted" where no trial was interrupted) share it, and a trial aborted, a note or a body
    size entered since leaves it as it is."""
    cache = _cache(request)
    reference = _reference(request, session, exp, cache)
    drawn = used_records(records, res)
    return cache.figure((exp.id, name, fmt, fp.of_trials(r["trial_id"] for r in drawn), tuple(reference)),
                        lambda: render(name, drawn, modes_of(exp), res, reference, fmt))


@router.get("/{experiment_id}/figures/{filename}", responses={200: {
    "content": {"image/svg+xml": {}, "image/png": {}}, "description": "the figure (NAME.svg or NAME.png)"}})
def get_figure(experiment_id: ExperimentId, filename: str, request: Request, session: SessionDep,
               include: str | None = IncludeQuery):
    """One of the paper's figures for this experiment: ``NAME.svg`` or ``NAME.png``, NAME one of
    avoidance, follow, approaches, episodes, speeds, carefulness."""
    name, _, fmt = filename.rpartition(".")
    if name not in FIGURES or fmt not in FORMATS:
        raise HTTPException(404, f"no figure {filename!r}: ask for NAME.svg or NAME.png with NAME one of {', '.join(FIGURES)}")
    exp, inc, fp, records, res = _results(request, session, experiment_id, include)
    data = figure_bytes(request, session, exp, inc, fp, records, res, name, fmt)
    return Response(data, media_type=FORMATS[fmt], headers={"Cache-Control": "no-cache"})


@router.get("/{experiment_id}/trials.csv", responses={200: {"content": {"text/csv": {}},
                                                           "description": "one row per trial"}})
def get_csv(experiment_id: ExperimentId, request: Request, session: SessionDep, include: str | None = IncludeQuery):
    """One row per analysed trial (the results' trial table), units in the header."""
    exp, _inc, _fp, _records, res = _results(request, session, experiment_id, include)
    return Response(trials_csv(res), media_type="text/csv; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="experiment-{exp.id}-trials.csv"'})


def write_archive(path: str, request: Request, session, exp, inc, fp, records, res, videos: bool = False) -> None:
    data_dir = request.app.state.settings.data_dir
    figures = {n: figure_bytes(request, session, exp, inc, fp, records, res, n, "svg") for n in FIGURES}
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("trials.csv", trials_csv(res))
        z.writestr("results.json", json.dumps(results_document(exp, inc, res), indent=1, allow_nan=False))
        z.writestr("report.html", report_html(res, figures, f"Experiment {exp.id}: {exp.name}"))
        for n, svg in figures.items():
            z.writestr(f"figures/{n}.svg", svg)
        used = {r["trial_id"] for r in res["trials"]}
        for r in records:
            if r["trial_id"] in used and r.get("track_file"):
                p = data_dir / r["track_file"]
                if p.is_file():
                    z.write(p, f"tracks/{p.name}", compress_type=zipfile.ZIP_STORED)
                if videos:  # the camera trials' videos with their index and background (docs/video.md)
                    from controller.video.files import VideoFiles

                    for v in VideoFiles(p).all():
                        z.write(v, f"videos/{v.name}", compress_type=zipfile.ZIP_STORED)


@router.get("/{experiment_id}/archive", responses={200: {"content": {"application/zip": {}},
                                                         "description": "results, figures, trials.csv"}})
def get_archive(experiment_id: ExperimentId, request: Request, session: SessionDep, include: str | None = IncludeQuery,
                videos: bool = Query(False, description="also the camera trials' videos (videos/: the video, its "
                                                         "index and background; docs/video.md)")):
    """A zip of the analysed trials' track files, trials.csv, results.json, report.html and the figures
    (with ``?videos=1`` also their videos)."""
    exp, inc, fp, records, res = _results(request, session, experiment_id, include)
    fd, path = tempfile.mkstemp(prefix="tankside-archive-", suffix=".zip")
    os.close(fd)
    try:
        write_archive(path, request, session, exp, inc, fp, records, res, videos=videos)
    except BaseException:
        os.unlink(path)
        raise
    return FileResponse(path, media_type="application/zip", filename=f"experiment-{exp.id}.zip",
                        background=BackgroundTask(os.unlink, path))


# ---------------------------------------------------------------------------------- pre-trials
def check_reference(request: Request, session, reference_experiment_id: int) -> tuple[float, list[float]]:
    """The reference pre-trial's (mean, distribution); 404 unknown, 409 not a pre-trial or no finished trial."""
    try:
        return reference_values(session, _cache(request), reference_experiment_id)
    except ReferenceMissing as err:
        raise HTTPException(err.status, str(err)) from None


def record_values(request: Request, session, exp: Experiment, trials) -> None:
    """Store the fixed value and reference distribution on newly queued trials (server/experiment_results.py)."""
    try:
        record_trial_values(session, _cache(request), exp, trials)
    except ReferenceMissing as err:
        raise HTTPException(err.status, str(err)) from None
