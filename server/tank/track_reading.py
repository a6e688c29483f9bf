"""Reading a trial's track file for the service: its summary and events (crash recovery, failed
trials) and its trace for the trial page. The file format: docs/track-format.md."""

from __future__ import annotations

import math
import time
from pathlib import Path

from controller.config import TanksideConfig
from controller.messages import TRACE_FIELDS, TRACE_INTERVAL_S, finite, json_safe
from controller.trial_log import PHASE_NAMES, STAGE_NAMES, Event


def analyse_track(path: Path, cfg: TanksideConfig, retry_s: float = 0.0) -> tuple[dict | None, list[Event], str | None]:
    """(summary, events, problem) of a track file; summary None and a one-line problem if unreadable.
    ``retry_s``: keep trying this long (a file still open for writing by another process)."""
    from controller.analysis.summary import summarise
    from controller.tracks import TrackError, read_track

    deadline = time.monotonic() + retry_s
    while True:
        try:
            track = read_track(path)
            break
        except (TrackError, OSError) as err:
            if time.monotonic() >= deadline:
                return None, [], f"the track could not be read: {err}"
            time.sleep(0.2)
    try:
        return json_safe(summarise(track, cfg)), list(track.events), None
    except Exception as err:  # noqa: BLE001 - a summary that fails must not stop recovery
        return None, list(track.events), f"the track could not be analysed: {err}"


def trace_from_track(path: Path, max_hz: float = 1.0 / TRACE_INTERVAL_S) -> dict:
    """The recorded trace of a trial ({field: [values]}, the fields of controller.messages.TracePoint),
    downsampled to at most ``max_hz``. Stages and phases by name (the file stores codes and names)."""
    import numpy as np

    from controller.tracks import read_track

    track = read_track(path)
    every = max(1, int(math.ceil(track.frequency_hz / max_hz - 1e-9)))
    ts = track.tankside or {}
    n = track.n_steps
    idx = np.arange(0, n, every)
    if n and idx[-1] != n - 1:  # always end with the last sample (the trial's end)
        idx = np.append(idx, n - 1)

    def arr(name):
        a = ts.get(name)
        return [finite(x) for x in np.asarray(a, dtype=float)[idx]] if a is not None else [None] * len(idx)

    def codes(name, default_names):
        a = ts.get(name)
        if a is None:
            return [None] * len(idx)
        names = track.value_names.get(name) or default_names
        return [names[int(c)] if 0 <= int(c) < len(names) else None for c in np.asarray(a)[idx]]

    def xy(ent):
        if ent is None:
            return [None] * len(idx)
        pos = np.asarray(ent.positions, dtype=float)[idx]
        return [None if not np.all(np.isfinite(p)) else [round(float(p[0]), 2), round(float(p[1]), 2)] for p in pos]

    trace = {
        "t_s": arr("t_s") if "t_s" in ts else [finite(i * track.dt_s) for i in idx],
        "trial_time_s": arr("trial_time_s"),
        "stage": codes("stage", STAGE_NAMES),
        "phase": codes("phase", PHASE_NAMES),
        "carefulness": arr("carefulness"),
        "avoidance_score": arr("avoidance_score"),
        "follow_score": arr("follow_score"),
        "fish_xy": xy(track.fish[0] if track.fish else None),
        "robot_xy": xy(track.robot),
    }
    out = {k: trace[k] for k in TRACE_FIELDS}
    out.update(entities_trace(track, idx))
    return out


ORIENTATION_NOTES = {
    "flipped_y": "{name}: the file's orientations are flipped in y against its motion; drawn as the motion shows",
    "disagrees": "{name}: the file's orientations do not agree with its motion; the heading drawn is the motion's",
    "none": "{name}: no orientations to check; the heading drawn is the motion's",
}


def entities_trace(track, idx) -> dict:
    """Every individual of the file: ``fish`` [{name, xy, heading_rad}], ``robot`` {name, xy, heading_rad} or
    null, ``start_box`` (the file's trials start in a box: ours with the box), and ``notes`` on what was drawn
    (the orientations checked against the motion, controller/tracks/orientation.py)."""
    import numpy as np

    from controller.tracks.orientation import headings_to_draw

    notes = []

    def one(ent):
        pos = np.asarray(ent.positions, dtype=float)
        heads, verdict = headings_to_draw(pos, np.asarray(ent.orientations, dtype=float))
        if verdict != "agrees":
            notes.append(ORIENTATION_NOTES[verdict].format(name=ent.name))
        p = pos[idx]
        return {"name": ent.name,
                "xy": [None if not np.all(np.isfinite(q)) else [round(float(q[0]), 2), round(float(q[1]), 2)] for q in p],
                "heading_rad": [finite(round(float(x), 4)) if np.isfinite(x) else None for x in heads[idx]]}

    fish = [one(f) for f in track.fish]
    robot = one(track.robot) if track.robot is not None else None
    ours = track.tankside is not None and "stage" in (track.tankside or {})
    if len(fish) > 1:
        notes.insert(0, f"{len(fish)} fish in the file" + ("" if robot else ", no robot"))
    elif robot is None:
        notes.insert(0, "no robot in the file")
    return {"fish": fish, "robot": robot, "start_box": bool(ours and track.params.get("use_start_box", True)),
            "notes": notes}
