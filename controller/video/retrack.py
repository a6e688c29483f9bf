"""Re-tracking a stored trial video: the frames decoded again and tracked with the tank's recorded
corners and starting background and the given tracking settings, into a robofish track file.

The new track has one row per step of the live track (same clock, same frequency): a frame the recorder
dropped is a row without poses. In the first frame each target is labelled at its live-tracked position,
as an operator marks the fish and the replica once (docs/tracking.md); from then on the tracker is on its
own (no robot prior: the commands are not replayed). :func:`fish_distance_cm` compares two tracks.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Callable

import numpy as np

from controller.config import TanksideConfig, config_from_dict, dump_config
from controller.trial_log import Phase, Stage, StepRow
from controller.video.files import VideoFiles, VideoMissing, read_index


def trial_config(track) -> TanksideConfig:
    """The configuration the live trial ran with (stored with its track)."""
    text = track.params.get("configuration_toml") or track.attrs.get("configuration_toml")
    return config_from_dict(tomllib.loads(text)) if text else TanksideConfig()


def retrack(track_path: str | Path, out: str | Path, cfg: TanksideConfig | None = None,
            progress: Callable[[int, int], None] | None = None) -> dict:
    """Track the video of the trial whose track is ``track_path`` again into ``out``; ``cfg``: the
    tracking settings (None: the trial's own). Returns the counts and the distance to the live track."""
    import av
    import cv2

    from controller.tracking.background import BackgroundModel
    from controller.tracking.calibration import Calibration
    from controller.tracking.tracker import Tracker
    from controller.tracks import TrackWriter, read_track

    track_path = Path(track_path)
    if Path(out).resolve() == track_path.resolve():
        raise ValueError("the re-track's file would replace the live track; choose another file")
    files = VideoFiles(track_path)
    index = read_index(track_path)
    meta = index.meta
    live = read_track(track_path)
    cfg = cfg or trial_config(live)
    if not meta.get("corners_px") or not meta.get("background"):
        raise VideoMissing("the video was recorded without the tank's corners and background")
    bg_image = cv2.imread(str(files.background), cv2.IMREAD_GRAYSCALE)
    if bg_image is None:
        raise VideoMissing(f"the background image {files.background.name} is missing")
    tc = cfg.tracking
    cal = Calibration([tuple(c) for c in meta["corners_px"]], cfg.tank.width_cm, cfg.tank.height_cm)
    background = BackgroundModel(bg_image, rate=tc.background_rate, stripes=tc.background_stripes)
    n_fish = int(meta.get("n_fish", len(live.fish)))
    lengths = list(meta.get("fish_lengths_cm") or [cfg.guppy.body_length_cm] * n_fish)
    has_robot = bool(meta.get("robot", live.robot is not None))
    dt_s = live.dt_s
    tracker = Tracker(tc, cal, background, fish_lengths_cm=lengths,
                      robot_length_cm=meta.get("robot_length_cm") if has_robot else None, dt_s=dt_s)
    live_t = np.asarray(live.tankside["t_s"]) if live.tankside is not None else np.arange(live.n_steps) * dt_s
    n_rows = len(live_t)
    row_of = {round(float(t) / dt_s): i for i, t in enumerate(live_t)}
    entities = list(live.fish) + ([live.robot] if has_robot and live.robot is not None else [])

    def live_pose(row: int):
        out_ = []
        for e in entities:
            x, y = e.positions[row]
            out_.append(None if math.isnan(x) else (float(x), float(y)))
        return out_

    writer = TrackWriter(path=Path(out), fish_names=[f"fish_{i + 1}" for i in range(n_fish)],
                         robot_name="robot_1" if has_robot else None, dt_s=dt_s,
                         attrs={"source": "tankside retrack", "video": meta.get("video", ""),
                                "retracked_from": track_path.name, "phases_known": False,
                                "tank_corners_px": cal.as_text(),
                                "configuration_toml": dump_config(cfg)})
    empty = StepRow(step=0, t_s=0.0, stage=Stage.TRIAL, phase=Phase.STOPPED, fish=[None] * n_fish,
                       robot=None, target_cm=None, carefulness=math.nan, avoidance_score=math.nan,
                       follow_score=math.nan, quality=0.0)
    frames = lost = 0
    next_row = 0
    labelled = False
    try:
        with av.open(str(files.video)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            for i, frame in enumerate(container.decode(stream)):
                if i >= index.frames:
                    break
                t = index.t_s[i]
                row = row_of.get(round(t / dt_s))
                if row is None or row < next_row:
                    continue
                while next_row < row:  # the recorder dropped these frames: rows without poses
                    writer.append(_replace(empty, next_row, float(live_t[next_row])))
                    next_row += 1
                image = frame.to_ndarray(format="gray")
                labels = None if labelled else live_pose(row)
                labelled = True
                res = tracker.update(image, t, labels_cm=labels)
                fish = list(res.fish)
                if any(p is None for p in fish) or (has_robot and res.robot is None):
                    lost += 1
                writer.append(StepRow(step=row, t_s=float(live_t[row]), stage=Stage.TRIAL, phase=Phase.STOPPED,
                                         fish=fish, robot=res.robot if has_robot else None, target_cm=None,
                                         carefulness=math.nan, avoidance_score=math.nan, follow_score=math.nan,
                                         quality=res.quality))
                next_row = row + 1
                frames += 1
                if progress is not None:
                    progress(frames, index.frames)
        while next_row < n_rows:
            writer.append(_replace(empty, next_row, float(live_t[next_row])))
            next_row += 1
        summary = {"frames": frames, "frames_lost": lost, "dropped": index.dropped, "rows": n_rows}
        writer.close(summary)
    except BaseException:
        writer.close()
        Path(out).unlink(missing_ok=True)
        raise
    return {**summary, "fish_distance_median_cm": fish_distance_cm(live, read_track(Path(out)))}


def _replace(rec: StepRow, step: int, t_s: float) -> StepRow:
    from dataclasses import replace

    return replace(rec, step=step, t_s=t_s)


def fish_distance_cm(a, b) -> float | None:
    """The median distance (cm) between the fish of two tracks of one trial, over the frames where both
    have a pose (None: no such frame)."""
    d = []
    for ea, eb in zip(a.fish, b.fish):
        n = min(len(ea.positions), len(eb.positions))
        diff = np.hypot(*(ea.positions[:n] - eb.positions[:n]).T)
        d.append(diff[~np.isnan(diff)])
    d = np.concatenate(d) if d else np.empty(0)
    return float(np.median(d)) if d.size else None
