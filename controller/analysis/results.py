"""An experiment's results (docs/method.md §8, §9): the paper's comparisons from the trials' summaries and
per-trial arrays. Pure: no files, no database; the service, `tankside report` and the tests hand in
the trial records.

A trial record is a :class:`controller.analysis.trial_record.TrialRecord`::

    {"trial_id": 3, "fish_tag": "F3", "body_size_mm": 28.0 | None, "mode": "competent",
     "status": "completed", "summary": {...} | None, "series": {...} | None, "problem": str | None}

``summary`` is :func:`controller.analysis.summary.summarise`'s, ``series`` is
:func:`controller.analysis.series.trial_series`'s; ``problem`` says why the track could not be used.

:func:`experiment_results` returns one JSON-safe dict (docs/analysis.md lists every key). Group 1 of
every comparison is the competent mode, group 2 the control mode; CLES = P(competent > control) +
0.5 P(=).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controller.analysis.counting import what_counts
from controller.analysis.series import CAREFULNESS_BINS, approaches_before_follow
from controller.analysis.trial_record import TrialRecord
from controller.analysis.stats import (
    TREATMENT_KEYS,
    format_mann_whitney,
    format_t,
    mann_whitney,
    t_per_approach_index,
    unpaired_t,
)
from controller.statuses import DEFAULT_INCLUDED_STATUSES, INCLUDABLE_STATUSES

DEFAULT_INCLUDE: tuple[str, ...] = tuple(s.value for s in DEFAULT_INCLUDED_STATUSES)
INCLUDABLE: tuple[str, ...] = tuple(s.value for s in INCLUDABLE_STATUSES)
MAX_APPROACH_INDEX = 15
FIRST_MINUTES_S = 180.0  # "episodes that began in the first 3 minutes" (docs/method.md §9)
NO_TRIAL = "no finished trial yet"
# summary keys that are settings or lists, not per-trial measures: no comparison for them
NOT_COMPARED = ("frequency_hz", "follow_before_approaches_s", "file_duration_s")


def check_include(include: Sequence[str]) -> tuple[str, ...]:
    """The statuses to analyse, once each and in the order of ``INCLUDABLE`` whatever the order given (a set:
    "stopped,completed" is the same analysis, and the same cached results, as "completed,stopped"); ValueError
    naming the bad one (aborted trials are never analysed)."""
    given = set()
    for s in include:
        s = s.strip()
        if not s:
            continue
        if s not in INCLUDABLE:
            raise ValueError(f"include: {s!r} is not one of {', '.join(INCLUDABLE)} (aborted trials are never analysed)")
        given.add(s)
    if not given:
        raise ValueError(f"include: name at least one of {', '.join(INCLUDABLE)}")
    return tuple(s for s in INCLUDABLE if s in given)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def compared_keys(summaries: Sequence[dict]) -> list[str]:
    """The paper's keys first, then every other numeric summary key, in order of appearance."""
    keys = list(TREATMENT_KEYS)
    for s in summaries:
        for k, v in s.items():
            if k not in keys and k not in NOT_COMPARED and (_number(v) or v is None) and k not in ("mode", "status", "fish"):
                keys.append(k)
    return keys


def comparison(s1: Sequence[dict], s2: Sequence[dict], names: tuple[str, str], keys: Sequence[str]) -> dict:
    """Mann-Whitney U per key with the paper's one-line text; ``{"missing": why}`` where a group has no value."""
    out = {}
    for key in keys:
        a = [s.get(key) for s in s1 if _number(s.get(key))]
        b = [s.get(key) for s in s2 if _number(s.get(key))]
        if not a or not b:
            out[key] = {"missing": f"no values of {key} for "
                        + " and ".join(n for n, g in zip(names, (a, b)) if not g), "N1": len(a), "N2": len(b)}
            continue
        r = mann_whitney(a, b)
        r["text"] = format_mann_whitney(r, names)
        # the paper quotes the effect size of the larger direction (e.g. CLES=.76 where the competent
        # values are the smaller): max(CLES, 1 - CLES), next to the directed CLES
        r["CLES_larger"] = max(r["CLES"], 1.0 - r["CLES"])
        out[key] = r
    return out


def body_size_test(sizes_1: Sequence[float], sizes_2: Sequence[float], names: tuple[str, str]) -> dict:
    """Unpaired Student t of the body sizes (mm) with the paper's text, or ``{"missing": why}``."""
    try:
        r = unpaired_t(sizes_1, sizes_2)
    except ValueError as err:
        return {"missing": f"body sizes: {err}; enter the fish's standard length after each trial",
                "N1": len(sizes_1), "N2": len(sizes_2)}
    r["text"] = format_t(r, names)
    return r


def pooled(summaries: Sequence[dict], series: Sequence[dict | None]) -> dict:
    """The pooled figures the paper quotes (docs/method.md §9): following as a share of all trial time,
    and the episodes (and their following time) that began in the first 3 minutes of the trial."""
    total = float(sum(s.get("duration_s") or 0.0 for s in summaries))
    follow = float(sum(s.get("follow_total_s") or 0.0 for s in summaries))
    episodes = [e for se in series if se for e in se["follow_episodes_s"]]
    early = [e for e in episodes if e[0] < FIRST_MINUTES_S]
    early_s = float(sum(b - a for a, b in early))
    ep_total = float(sum(b - a for a, b in episodes))
    return {
        "trials": len(summaries),
        "trial_time_s": round(total, 3),
        "following_s": round(follow, 3),
        "following_share": round(follow / total, 4) if total > 0 else None,
        "episodes": len(episodes),
        "episodes_first_3_min": len(early),
        "following_first_3_min_s": round(early_s, 3),
        "following_first_3_min_share": round(early_s / ep_total, 4) if ep_total > 0 else None,
        "text": (f"following totalled {follow / 3600:.2g} h of {total / 3600:.3g} h "
                 f"({100 * follow / total:.0f} %); {len(early)} of {len(episodes)} episodes began in the first "
                 f"3 min ({early_s / 60:.3g} min of {ep_total / 60:.3g} min of following)") if total > 0 else None,
    }


def carefulness_distribution(series: Sequence[dict | None]) -> dict:
    """The 10-bin normalised frequencies and the mean of every carefulness value of the trials
    (the paper's pre-trial reference table, docs/method.md §4)."""
    counts = np.zeros(CAREFULNESS_BINS)
    total, n = 0.0, 0
    for se in series:
        if se:
            counts += np.asarray(se["carefulness_counts"], dtype=np.float64)
            total += se["carefulness_sum"]
            n += se["carefulness_n"]
    if n == 0:
        return {"frequencies": None, "mean": None, "values": 0}
    return {"frequencies": [round(float(c), 6) for c in counts / counts.sum()], "mean": round(total / n, 6), "values": n}


def approaches_for_following(series: Sequence[dict | None], grid_s: Sequence[float]) -> list[list[int | None]]:
    """Per trial, for each X of ``grid_s``: approaches needed for following of at least X s (None: never)."""
    return [[approaches_before_follow(se["follow_episodes_s"], se["approach_starts_s"], x) for x in grid_s]
            if se else [None] * len(grid_s) for se in series]


def experiment_results(records: Sequence[TrialRecord], modes: Sequence[str], include: Sequence[str] = DEFAULT_INCLUDE,
                       kind: str = "experiment", session_fields: Sequence[dict] = ()) -> dict:
    """The results object of one experiment (docs/analysis.md): see the module docstring for ``records``.
    ``session_fields``: the experiment's session fields ``{name, kind, unit}``; each analysed trial's row
    carries its values under ``session`` and its notes under ``experimenter_notes``."""
    include = check_include(include)
    modes = list(modes)
    names = (modes[0], modes[1]) if len(modes) == 2 else None
    used, left_out = what_counts(records, include)
    by_mode = {m: [r for r in used if r["mode"] == m] for m in modes}
    rows = [{"trial_id": r["trial_id"], "fish_tag": r["fish_tag"], "body_size_mm": r.get("body_size_mm"),
             "mode": r["mode"], "status": r["status"], **{k: v for k, v in r["summary"].items() if k not in ("mode", "status")},
             "session": dict(r.get("session") or {}), "experimenter_notes": list(r.get("experimenter_notes") or [])}
            for r in used]
    out = {
        "kind": kind,
        "modes": modes,
        "include": list(include),
        "session_fields": [dict(f) for f in session_fields],
        "N": {m: len(v) for m, v in by_mode.items()},
        "trials": rows,
        "left_out": left_out,
        "message": None if used else NO_TRIAL,
        "comparison": {},
        "follow_by_approach_t": [],
        "body_size_t": None,
        "pooled": pooled([r["summary"] for r in used], [r.get("series") for r in used]),
        "carefulness": {m: carefulness_distribution([r.get("series") for r in v]) for m, v in by_mode.items()},
    }
    if kind == "pretrial":
        ref = carefulness_distribution([r.get("series") for r in used])
        out["reference_distribution"], out["reference_mean"] = ref["frequencies"], ref["mean"]
    if names is None or not used:
        return out
    s1 = [r["summary"] for r in by_mode[names[0]]]
    s2 = [r["summary"] for r in by_mode[names[1]]]
    out["comparison"] = comparison(s1, s2, names, compared_keys(s1 + s2))
    per_index = t_per_approach_index([s.get("follow_by_approach_s") or [] for s in s1],
                                     [s.get("follow_by_approach_s") or [] for s in s2], MAX_APPROACH_INDEX)
    for row in per_index:
        row["text"] = format_t(row, names) if row["t"] is not None else None
    out["follow_by_approach_t"] = per_index
    out["body_size_t"] = body_size_test([r["body_size_mm"] for r in by_mode[names[0]] if _number(r.get("body_size_mm"))],
                                        [r["body_size_mm"] for r in by_mode[names[1]] if _number(r.get("body_size_mm"))],
                                        names)
    return out
