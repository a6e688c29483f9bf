"""`tankside track VIDEO --tank-corners "x,y;x,y;x,y;x,y" --out FILE`: track a video into a track file.

Calibrate with the tank's four corners in pixels, clockwise from the top-left. The background is the
median of frames sampled over the whole video; then every frame is tracked (controller.tracking) and
written as one step of a robofish track file (controller.tracks.TrackWriter), with the per-frame
tracking quality under /tankside/quality. Missing poses are NaN.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from controller.commands.options import add_config_option
from controller.errors import UsageError
from controller.config import load_config
from controller.trial_log import Phase, Stage, StepRow

MAX_FISH = 50
NO_FISH_FRAMES = 250  # give up when no animal at all was found in this many first frames


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "track",
        help="track the fish (and the robot) in a video into a robofish track file",
        description="Track a top-camera video of the tank into a robofish track file (cm, y up).",
    )
    p.add_argument("video", metavar="VIDEO", help="a video file OpenCV can read")
    p.add_argument("--tank-corners", required=True, metavar="X,Y;X,Y;X,Y;X,Y",
                   help="the tank's corners in pixels, clockwise from the top-left")
    p.add_argument("--fish", type=int, default=1, metavar="N", help="number of live fish (default 1)")
    p.add_argument("--robot", action=argparse.BooleanOptionalAction, default=False,
                   help="the replica is in the tank (default: no)")
    p.add_argument("--out", required=True, metavar="FILE", help="track file to write (.hdf5)")
    p.add_argument("--fps", type=float, metavar="HZ", help="frame rate, if the file's own is wrong")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_config_option(p)
    p.set_defaults(func=run)


def _progress(done: int, total: int | None, t0: float, last: list[float], final: bool = False) -> None:
    now = time.monotonic()
    if not final and now - last[0] < 0.25:
        return
    last[0] = now
    rate = done / max(now - t0, 1e-9)
    if total:
        bar = int(30 * done / total)
        msg = f"\rtracking [{'#' * bar}{'.' * (30 - bar)}] {done}/{total} frames, {rate:.0f} frames/s"
    else:
        msg = f"\rtracking {done} frames, {rate:.0f} frames/s"
    print(msg, end="\n" if final else "", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    # imported here, not at the top: `tankside --help` and the other commands need not load the tracker
    from controller.tracking.background import BackgroundModel
    from controller.tracking.calibration import Calibration, CalibrationError
    from controller.tracking.sources import SourceError, VideoFileSource
    from controller.tracking.tracker import FrameError, Tracker

    from controller.tracks import TrackWriter

    cfg = load_config(args.config)
    if not 1 <= args.fish <= MAX_FISH:
        raise UsageError(f"--fish must be between 1 and {MAX_FISH}, got {args.fish}")
    if args.fps is not None and not 0 < args.fps <= 1000:
        raise UsageError(f"--fps must be in (0, 1000], got {args.fps}")
    try:
        cal = Calibration.from_text(args.tank_corners, cfg.tank.width_cm, cfg.tank.height_cm)
    except CalibrationError as err:
        raise UsageError(str(err)) from None
    try:
        src = VideoFileSource(args.video, fps=args.fps)
    except SourceError as err:
        raise UsageError(str(err)) from None
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        raise UsageError(f"the folder of --out does not exist: {out.parent}")
    for x, y in cal.corners_px:
        if not (-0.5 <= x <= src.width + 0.5 and -0.5 <= y <= src.height + 0.5):
            raise UsageError(f"tank corner ({x:g}, {y:g}) lies outside the {src.width}x{src.height} px frame")

    tc = cfg.tracking
    samples = src.sample(tc.background_samples)
    if not samples:
        raise UsageError(f"no frame could be read from {args.video}")
    if len({s.shape for s in samples}) != 1:
        raise UsageError(f"the frames of {args.video} change size")
    bg = BackgroundModel.from_frames(samples, rate=tc.background_rate, stripes=tc.background_stripes)
    tracker = Tracker(
        tc, cal, bg,
        fish_lengths_cm=[cfg.guppy.body_length_cm] * args.fish,
        robot_length_cm=cfg.robot.body_length_cm if args.robot else None,
        dt_s=1.0 / src.fps,
    )
    fish_names = [f"fish_{i + 1}" for i in range(args.fish)]
    attrs = {
        "source": "tankside track",
        "video": str(Path(args.video).name),
        "tank_corners_px": cal.as_text(),
        "phases_known": False,
    }
    writer = None
    t0 = time.monotonic()
    last = [0.0]
    frames = lost = predicted = 0
    found_any = False
    try:
        writer = TrackWriter(out, fish_names=fish_names, robot_name="robot_1" if args.robot else None,
                             dt_s=1.0 / src.fps, attrs=attrs)
        while True:
            fr = src.read()
            if fr is None:
                break
            try:
                res = tracker.update(fr.image, fr.t_s)
            except FrameError as err:
                raise UsageError(f"frame {fr.index}: {err}") from None
            poses = list(res.fish) + ([res.robot] if args.robot else [])
            found_any = found_any or any(p is not None for p in poses)
            if not found_any and frames + 1 >= NO_FISH_FRAMES:
                raise UsageError(
                    f"no fish found in the first {frames + 1} frames of {args.video} "
                    "(empty tank, or wrong corners / threshold)"
                )
            if any(p is None for p in poses):
                lost += 1
            elif res.quality < 0.5:
                predicted += 1
            writer.append(StepRow(
                step=frames, t_s=fr.t_s, stage=Stage.TRIAL, phase=Phase.STOPPED, fish=list(res.fish),
                robot=res.robot, target_cm=None, carefulness=float("nan"), avoidance_score=float("nan"),
                follow_score=float("nan"), quality=res.quality,
            ))
            frames += 1
            if not args.quiet:
                _progress(frames, src.frame_count, t0, last)
        if src.status.startswith("failed"):
            raise UsageError(f"reading {args.video} failed after {frames} frames: {src.status}")
        if not found_any:
            raise UsageError(f"no fish found in {args.video} (empty tank, or wrong corners / threshold)")
        summary = {"frames": frames, "frames_lost": lost, "frames_predicted": predicted,
                   "full_frame_searches": tracker.full_frames}
        writer.close(summary)
        writer = None
    except BaseException:
        if writer is not None:
            writer.close()
            out.unlink(missing_ok=True)
        raise
    finally:
        src.close()
    if not args.quiet:
        _progress(frames, src.frame_count, t0, last, final=True)
    pct = 100.0 * lost / max(frames, 1)
    print(f"tracked {frames} frames of {args.video} -> {out}: {lost} frames lost ({pct:.1f} %), "
          f"{predicted} predicted", file=sys.stderr)
    return 0
