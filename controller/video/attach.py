"""Recording a TrialRun's camera: a VideoRecorder built from its world and attached to the run."""

from __future__ import annotations

from controller.video.recorder import VideoRecorder
from controller.video.settings import VideoSettings


def has_camera(world) -> bool:
    """The world sees the tank through a camera of ours: frames (``last_frame``), a calibration and a
    tracker (a simulated tank tracked on its rendered camera, a real tank's camera). An outside tracker's
    poses (BioTracker) and a simulated tank tracked from its truth have no frames to record."""
    return world.has_camera  # declared by every World (controller/world.py)


def record_video(run, settings: VideoSettings) -> VideoRecorder | None:
    """Start recording the camera of ``run`` (a controller.loop.TrialRun) beside its track file; None when
    its world has no camera. The run offers every frame (TrialRun.step) and closes the video (finish)."""
    world = run.world
    if not has_camera(world):
        return None
    cal, tracker = world.calibration, world.tracker
    bg = world.background.image
    height, width = bg.shape[:2]
    lengths = [float(t.length_cm) for t in tracker.targets if t.kind == "fish"]
    extra = {"fish_lengths_cm": lengths, "robot_length_cm": run.cfg.robot.body_length_cm if world.has_robot else None,
             "n_fish": int(world.n_fish), "robot": bool(world.has_robot), "dt_s": run.dt_s}
    recorder = VideoRecorder(run.track_path, settings, width_px=width, height_px=height, fps=1.0 / run.dt_s,
                             corners_px=cal.corners_px, background=bg, extra=extra)
    run.video = recorder
    world.frame_buffers = recorder  # the camera writes each frame into the recorder's ring: no copy in the step
    return recorder
