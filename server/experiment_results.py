"""An experiment's results in the service: its trials from the database and their tracks from the data
folder, handed to the pure controller.analysis.results / figures, with a cache per experiment.

- :func:`load_records` turns the experiment's trials into trial records (controller/analysis/results.py):
  the stored summary, the latest body size of the fish, and the per-trial arrays read from the track.
  A track missing or unreadable makes its trial a record with ``problem`` (listed and left out).
- :class:`ResultsCache` keeps, per experiment and ``include``, the records and the results object. It is
  valid while the experiment's *fingerprint* (two queries: each trial's id, status, end time, track file,
  and the fish's latest body-size row; and each track file's size and modification time) is unchanged;
  a trial that ends changes it, and so does a body size entered later or a track file lost. The arrays of each
  track are cached by (path, size, modification time), so after a trial ends only its own track is read.
  When the tank service publishes the end of a trial, the cache drops that experiment and recomputes it
  in a background thread (:meth:`ResultsCache.trial_changed`), so the next page load is warm.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from sqlmodel import Session, col, func, select

from controller.analysis.results import experiment_results
from controller.analysis.trial_record import TrialRecord
from controller.config import TanksideConfig
from controller.modes import Mode
from controller.statuses import FINISHED_STATUSES, INCLUDABLE_STATUSES, TrialStatus
from server.models import BodySize, Experiment, Fish, Trial, TrialEvent

log = logging.getLogger("tankside.results")


def json_safe(v):
    """Plain JSON values: numpy scalars to Python, NaN and infinities to None."""
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if hasattr(v, "item"):  # numpy scalar
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def modes_of(exp: Experiment) -> list[str]:
    """The experiment's modes: competent and its control mode; competent only for a pre-trial."""
    return [Mode.COMPETENT] if exp.kind == "pretrial" or exp.control_mode is None else [Mode.COMPETENT, exp.control_mode]


def _latest_sizes(session: Session, fish_ids: set[int]) -> dict[int, tuple[int, float]]:
    sizes: dict[int, tuple[int, float]] = {}
    if not fish_ids:
        return sizes
    for fid, bid, mm in session.exec(
        select(BodySize.fish_id, BodySize.id, BodySize.standard_length_mm)
        .where(col(BodySize.fish_id).in_(fish_ids)).order_by(col(BodySize.measured_at), col(BodySize.id))
    ):
        sizes[fid] = (bid, mm)  # ascending: the last one wins
    return sizes


def _file_state(data_dir: Path, rel: str | None) -> tuple[int, int] | None:
    if not rel:
        return None
    try:
        st = (data_dir / rel).stat()
    except OSError:
        return None
    return st.st_size, st.st_mtime_ns


class Fingerprint(NamedTuple):
    """What an experiment's results depend on (compared whole: equal fingerprints, equal results)."""

    experiment: tuple  # kind, control mode, session fields
    trials: tuple  # per finished trial (aborted ones too: they are listed as left out): id, status, end, track ...
    files: tuple  # per trial in ``trials``: its track file's (size, mtime) or None
    sizes: tuple  # the fish's latest body-size rows
    notes: tuple  # (count, latest id) of the trials' notes

    def of_trials(self, trial_ids) -> tuple:
        """The part that some of the trials' figures depend on: the experiment and those trials' rows and files
        (not the other trials, body sizes or notes, which no figure draws)."""
        ids = set(trial_ids)
        return (self.experiment, tuple((row, f) for row, f in zip(self.trials, self.files) if row[0] in ids))


def fingerprint(session: Session, exp: Experiment, data_dir: Path) -> Fingerprint:
    """What the results depend on: the trials and body sizes in the database, the track files on disk."""
    rows = session.exec(
        select(Trial.id, Trial.status, Trial.ended_at, Trial.track_file, Trial.fish_id, Trial.mode, Trial.excluded,
               Trial.excluded_reason, Trial.session)
        .where(Trial.experiment_id == exp.id, col(Trial.status).in_(FINISHED_STATUSES)).order_by(col(Trial.id))
    ).all()
    sizes = _latest_sizes(session, {r[4] for r in rows})
    files = tuple(_file_state(data_dir, r[3]) for r in rows)
    rows = tuple((*r[:8], repr(sorted((r[8] or {}).items()))) for r in rows)  # (the JSON session as text)
    notes = session.exec(select(func.count(), func.max(TrialEvent.id)).select_from(TrialEvent).join(
        Trial, Trial.id == TrialEvent.trial_id).where(Trial.experiment_id == exp.id, TrialEvent.type == "note")).one()
    return Fingerprint((exp.kind, exp.control_mode, repr(exp.session_fields)), rows, files,
                       tuple(sorted(sizes.items())), tuple(notes))


@dataclass
class _Extract:
    key: tuple
    summary: dict | None
    series: dict | None
    problem: str | None


class TrackExtracts:
    """Per track file: (summary computed if the trial has none, series, problem), by path, size, mtime."""

    def __init__(self, cfg: TanksideConfig) -> None:
        self.cfg = cfg
        self._by_path: dict[Path, _Extract] = {}
        self._lock = threading.Lock()
        self.reads = 0

    def get(self, path: Path, stored_summary: dict | None) -> tuple[dict | None, dict | None, str | None]:
        try:
            st = path.stat()
        except OSError:
            return None, None, f"the track file is missing: {path.name}"
        key = (st.st_size, st.st_mtime_ns, stored_summary is None)
        with self._lock:
            hit = self._by_path.get(path)
        if hit is not None and hit.key == key:
            return hit.summary, hit.series, hit.problem
        ex = self._read(path, stored_summary, key)
        with self._lock:
            self._by_path[path] = ex
        return ex.summary, ex.series, ex.problem

    def _read(self, path: Path, stored_summary: dict | None, key: tuple) -> _Extract:
        from controller.analysis.series import trial_series
        from controller.analysis.summary import summarise
        from controller.tracks import TrackError, read_track

        self.reads += 1
        try:
            track = read_track(path)
        except (TrackError, OSError) as err:
            return _Extract(key, None, None, f"the track could not be read: {err}")
        try:
            summary = stored_summary if stored_summary is not None else json_safe(summarise(track, self.cfg))
            return _Extract(key, summary if stored_summary is None else None,
                            json_safe(trial_series(track, self.cfg, summary)), None)
        except Exception as err:  # noqa: BLE001 - one bad track must not stop an experiment's results
            return _Extract(key, None, None, f"the track could not be analysed: {err}")


def load_records(session: Session, exp: Experiment, data_dir: Path, extracts: TrackExtracts) -> list[TrialRecord]:
    """The experiment's finished trials as trial records (controller/analysis/trial_record.py)."""
    trials = list(session.exec(select(Trial).where(Trial.experiment_id == exp.id,
                                                   col(Trial.status).in_(FINISHED_STATUSES)).order_by(col(Trial.id))))
    fish_ids = {t.fish_id for t in trials}
    tags = dict(session.exec(select(Fish.id, Fish.tag).where(col(Fish.id).in_(fish_ids))).all()) if fish_ids else {}
    sizes = _latest_sizes(session, fish_ids)
    notes = experimenter_notes(session, [t.id for t in trials])
    records = []
    for t in trials:
        rec = TrialRecord(trial_id=t.id, fish_tag=tags.get(t.fish_id, ""), body_size_mm=sizes.get(t.fish_id, (0, None))[1],
                          mode=t.mode, status=t.status, summary=t.summary, series=None, problem=None,
                          track_file=t.track_file, **trial_facts(t), experimenter_notes=notes.get(t.id, []))
        if t.status != TrialStatus.ABORTED:
            if not t.track_file:
                rec["problem"] = "the trial has no track file"
            else:
                summary, series, problem = extracts.get(data_dir / t.track_file, t.summary)
                if t.summary is None:
                    rec["summary"] = summary
                rec["series"], rec["problem"] = series, problem
        records.append(rec)
    return records


def experimenter_notes(session: Session, trial_ids: list[int]) -> dict[int, list[str]]:
    """The notes of each trial (the experimenter's and the service's, e.g. why it was interrupted), oldest first."""
    out: dict[int, list[str]] = {}
    if not trial_ids:
        return out
    for tid, text in session.exec(select(TrialEvent.trial_id, TrialEvent.text).where(
            col(TrialEvent.trial_id).in_(trial_ids), TrialEvent.type == "note").order_by(col(TrialEvent.id))):
        out.setdefault(tid, []).append(text)
    return out


def trial_facts(t: Trial) -> dict:
    """What the counting rule (controller/analysis/counting.py) needs of a trial besides its status and
    summary: whether it ever started and whether the experimenter excluded it (and why)."""
    return {"started": t.started_at is not None, "excluded": bool(t.excluded), "excluded_reason": t.excluded_reason,
            "session": dict(t.session or {})}


def count_records(session: Session, exp: Experiment) -> list[TrialRecord]:
    """The experiment's finished trials as trial records for counting (the experiment's ``analysed``):
    the stored summary, no per-trial arrays; the track's problem only if the trial names none."""
    trials = session.exec(select(Trial).where(Trial.experiment_id == exp.id,
                                              col(Trial.status).in_(FINISHED_STATUSES)).order_by(col(Trial.id)))
    return [TrialRecord(trial_id=t.id, mode=t.mode, status=t.status, summary=t.summary,
                        problem=None if t.track_file or t.status == TrialStatus.ABORTED else "the trial has no track file",
                        **trial_facts(t)) for t in trials]


MAX_RESULTS = 32  # (experiment, include) entries kept, least recently used first out
MAX_FIGURE_BYTES = 16 * 1024 * 1024  # rendered figures kept, all together


class ResultsCache:
    """Results per (experiment, include), valid while the experiment's fingerprint is unchanged.

    Bounded: at most :data:`MAX_RESULTS` results and :data:`MAX_FIGURE_BYTES` of rendered figures, least
    recently used first out (an entry is computed again when asked for after it went out)."""

    def __init__(self, cfg: TanksideConfig, data_dir: Path) -> None:
        self.cfg = cfg
        self.data_dir = data_dir
        self.extracts = TrackExtracts(cfg)
        self._entries: OrderedDict[tuple[int, tuple[str, ...]], tuple[tuple, list[dict], dict]] = OrderedDict()
        self._figures: OrderedDict[tuple, bytes] = OrderedDict()
        self.figure_bytes = 0
        self._lock = threading.Lock()
        self.computed = 0
        self.get_engine = lambda: None  # the service's engine, for the recompute after a trial ends

    def get(self, session: Session, exp: Experiment, include: tuple[str, ...]) -> tuple[tuple, list[dict], dict]:
        """(fingerprint, records, results) of the experiment, computed if the cache has no valid entry."""
        fp = fingerprint(session, exp, self.data_dir)
        key = (exp.id, include)
        with self._lock:
            hit = self._entries.get(key)
            if hit is not None and hit[0] == fp:
                self._entries.move_to_end(key)
                return hit
        records = load_records(session, exp, self.data_dir, self.extracts)
        from server.session_values import session_field_types

        results = experiment_results(records, modes_of(exp), include, exp.kind, session_field_types(exp))
        entry = (fp, records, results)
        with self._lock:
            self._entries[key] = entry
            self._entries.move_to_end(key)
            while len(self._entries) > MAX_RESULTS:
                self._entries.popitem(last=False)
            self.computed += 1
        return entry

    def figure(self, key: tuple, make) -> bytes:
        """A rendered figure by its key (server/routes/results.py figure_bytes: the experiment, name, format,
        fingerprint, the trials drawn and the reference), made once."""
        with self._lock:
            hit = self._figures.get(key)
            if hit is not None:
                self._figures.move_to_end(key)
                return hit
        data = make()
        with self._lock:
            old = self._figures.pop(key, None)
            self.figure_bytes += len(data) - (len(old) if old is not None else 0)
            self._figures[key] = data
            while self._figures and self.figure_bytes > MAX_FIGURE_BYTES:
                _, out = self._figures.popitem(last=False)
                self.figure_bytes -= len(out)
        return data

    def sizes(self) -> dict:
        """How much the cache holds: results entries, figures and their bytes, track extracts."""
        with self._lock:
            return {"results": len(self._entries), "figures": len(self._figures), "figure_bytes": self.figure_bytes,
                    "tracks": len(self.extracts._by_path)}

    def drop(self, experiment_id: int) -> None:
        """Forget the experiment's results. Its figures stay: each is keyed on the state of the trials it draws
        (a figure whose trials changed is never asked for again and goes out by the byte bound)."""
        with self._lock:
            for k in [k for k in self._entries if k[0] == experiment_id]:
                del self._entries[k]

    def trial_changed(self, trial: dict) -> None:
        """A trial subscriber of the live hub (``trial``: its JSON): when a trial has ended, drop its
        experiment's results and recompute them in the background (the default include), so the page stays
        warm."""
        if trial.get("status") not in FINISHED_STATUSES or trial.get("experiment_id") is None:
            return
        exp_id = int(trial["experiment_id"])
        self.drop(exp_id)
        if self.get_engine() is not None:
            threading.Thread(target=self._recompute, args=(exp_id,), daemon=True, name="tankside-results").start()

    def _recompute(self, experiment_id: int) -> None:
        from controller.analysis.results import DEFAULT_INCLUDE

        try:
            with Session(self.get_engine()) as s:
                exp = s.get(Experiment, experiment_id)
                if exp is not None:
                    self.get(s, exp, DEFAULT_INCLUDE)
        except Exception:  # noqa: BLE001 - a failed warm-up only means the next request computes
            log.exception("could not recompute the results of experiment %d", experiment_id)


def finished_count(session: Session, experiment_id: int) -> int:
    return session.exec(select(func.count()).select_from(Trial).where(
        Trial.experiment_id == experiment_id, col(Trial.status).in_(INCLUDABLE_STATUSES))).one()


# ---------------------------------------------------------------------------------- pre-trials
class ReferenceMissing(Exception):
    """The reference experiment cannot give a reference yet or is not a pre-trial (HTTP 409: the request is
    well-formed, the stored experiment does not fit it), or does not exist (404)."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


def reference_values(session: Session, cache: ResultsCache, reference_experiment_id: int) -> tuple[float, list[float]]:
    """(fixed value, reference distribution) measured by a pre-trial experiment: the mean and the 10-bin
    normalised frequencies of every carefulness value of its finished trials (docs/method.md §4)."""
    from controller.analysis.results import DEFAULT_INCLUDE

    ref = session.get(Experiment, reference_experiment_id)
    if ref is None:
        raise ReferenceMissing(f"reference_experiment_id: experiment {reference_experiment_id} not found", 404)
    if ref.kind != "pretrial":
        raise ReferenceMissing(f"reference_experiment_id: experiment {ref.id} ({ref.name!r}) is not a pretrial", 409)
    res = cache.get(session, ref, DEFAULT_INCLUDE)[2]
    if not res.get("reference_distribution"):
        raise ReferenceMissing(f"reference_experiment_id: pretrial experiment {ref.id} ({ref.name!r}) has no finished "
                               "trial with carefulness values yet; run one first", 409)
    return float(res["reference_mean"]), list(res["reference_distribution"])


def record_trial_values(session: Session, cache: ResultsCache, exp: Experiment, trials: list[Trial]) -> None:
    """Store on each new trial the fixed carefulness and the reference distribution it will run with: the
    reference pre-trial's when the experiment names one, else the service's configuration. A pre-trial's
    trials (competent only) use neither and record none."""
    if exp.kind == "pretrial":
        return
    if exp.reference_experiment_id is not None:
        fixed, dist = reference_values(session, cache, exp.reference_experiment_id)
    else:
        fixed, dist = cache.cfg.carefulness.fixed_value, list(cache.cfg.carefulness.reference_distribution)
    for t in trials:
        t.fixed_value, t.reference_distribution = fixed, dist
        session.add(t)


def with_trial_values(cfg: TanksideConfig, trial: Trial) -> TanksideConfig:
    """The trial's configuration with the fixed value and reference distribution recorded on the trial."""
    update = {}
    if trial.fixed_value is not None:
        update["fixed_value"] = float(trial.fixed_value)
    if trial.reference_distribution:
        update["reference_distribution"] = tuple(float(w) for w in trial.reference_distribution)
    if not update:
        return cfg
    return cfg.model_copy(update={"carefulness": cfg.carefulness.model_copy(update=update)})
