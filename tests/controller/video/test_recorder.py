"""The recorder with its real encoder process (controller/video/recorder.py): the camera writes each frame
into the slot the recorder hands out, no slot being encoded is handed out, a frame with no free slot is
dropped and counted, and the video decodes to the frames offered, in order. A stopped (SIGSTOP) encoder
stands for one that has fallen behind."""

from __future__ import annotations

import gc
import os
import signal
import time

import av
import numpy as np
import pytest

from controller.config import load_config
from controller.loop import simulated_trial
from controller.video.attach import record_video
from controller.video.files import read_index
from controller.video.recorder import VideoRecorder
from controller.video.settings import VideoSettings

W_PX, H_PX = 64, 48


def _levels(path) -> list[float]:
    with av.open(str(path)) as c:
        return [float(f.to_ndarray(format="gray").mean()) for f in c.decode(video=0)]


def _wait_for_a_free_slot(rec: VideoRecorder) -> np.ndarray:
    for _ in range(60_000):  # the encoder answers within milliseconds once it runs again
        buf = rec.frame_buffer()
        if buf is not None:
            return buf
        time.sleep(0.001)
    raise AssertionError("the encoder never freed a slot")


def test_frames_written_into_the_ring_are_encoded_and_a_frame_without_a_free_slot_is_dropped(tmp_path):
    rec = VideoRecorder(tmp_path / "t.hdf5", VideoSettings(queue_frames=3, quality=10), width_px=W_PX,
                        height_px=H_PX, fps=25.0)
    os.kill(rec._proc.pid, signal.SIGSTOP)  # noqa: SLF001 - the encoder falls behind: it frees nothing
    try:
        handed = []
        for i in range(3):
            buf = rec.frame_buffer()
            assert buf is not None and buf.shape == (H_PX, W_PX) and buf.dtype == np.uint8
            assert not any(np.shares_memory(buf, b) for b in handed)  # never a slot being encoded
            buf[:] = 40 + 20 * i
            assert rec.offer(buf, i * 0.04)
            handed.append(buf)
        assert rec.frame_buffer() is None  # all three being encoded
        own = np.full((H_PX, W_PX), 255, np.uint8)  # the camera draws into its own array meanwhile
        assert not rec.offer(own, 3 * 0.04)  # dropped and counted, not waited for
        assert rec.frame_buffer() is None and not rec.offer(own, 4 * 0.04)
        assert rec.dropped == 2
        assert all(int(b[0, 0]) == 40 + 20 * i for i, b in enumerate(handed))  # untouched while encoding
    finally:
        os.kill(rec._proc.pid, signal.SIGCONT)  # noqa: SLF001
    buf = _wait_for_a_free_slot(rec)
    assert any(np.shares_memory(buf, b) for b in handed)  # a freed slot comes back
    buf[:] = 160
    assert rec.offer(buf, 5 * 0.04)
    _wait_for_a_free_slot(rec)  # the camera asked and got one, but drew the frame elsewhere: copied in
    assert rec.offer(np.full((H_PX, W_PX), 200, np.uint8), 6 * 0.04)
    meta = rec.close()
    assert (meta["frames"], meta["dropped"], meta["finished"], meta["stopped"]) == (5, 2, True, None)
    levels = _levels(rec.path)
    assert len(levels) == 5
    assert np.allclose(levels, [40, 60, 80, 160, 200], atol=4)  # each frame as written, in order
    index = read_index(tmp_path / "t.hdf5")
    assert (index.frames, index.dropped) == (5, 2)
    assert index.t_s == pytest.approx([0.0, 0.04, 0.08, 0.2, 0.24])


def test_a_recorded_camera_trial_tracks_the_same_frames_as_one_without_and_copies_none(tmp_path):
    cfg = load_config(None, {"protocol": {"acclimatisation_s": 0.5, "trial_duration_s": 1.0,
                                          "lid_prompt_after_s": 0.5, "box_prompt_after_s": 0.5,
                                          "experimenter_reaction_s": 0.2}})
    plain = simulated_trial(cfg, "competent", 5, tmp_path / "plain.hdf5", camera=True, resolution=128)
    recorded = simulated_trial(cfg, "competent", 5, tmp_path / "rec.hdf5", camera=True, resolution=128)
    rec = record_video(recorded, VideoSettings(queue_frames=250))  # room for every frame: none dropped
    assert recorded.world.frame_buffers is rec
    in_ring = 0
    steps = 0
    while not plain.done:
        a, b = plain.step(), recorded.step()
        frame = recorded.world.last_frame
        in_ring += any(np.shares_memory(frame, rec._slots[s]) for s in range(rec.settings.queue_frames))  # noqa: SLF001
        assert np.array_equal(plain.world.last_frame, frame)  # the tracker sees the same frame
        assert (a.fish, a.robot) == (b.fish, b.robot)
        steps += 1
    assert recorded.done
    recorded.finish()
    plain.finish()
    # every frame that found a free slot was rendered straight into it (with 250 slots, the trial's
    # frames all find one unless the encoder is starved); the rest were dropped and counted
    index = read_index(tmp_path / "rec.hdf5")
    assert in_ring > 0 and in_ring == steps - rec.dropped
    assert (index.frames, index.dropped) == (in_ring, rec.dropped)
    assert len(_levels(rec.path)) == in_ring


def test_a_frame_drawn_into_the_ring_stays_readable_after_the_recorder_closed(tmp_path):
    """world.last_frame (and a live view's JPEG being made from it) may outlive the recorder: the ring is
    unmapped only with the last frame that lies in it."""
    rec = VideoRecorder(tmp_path / "t.hdf5", VideoSettings(queue_frames=2), width_px=W_PX, height_px=H_PX, fps=25.0)
    buf = rec.frame_buffer()
    buf[:] = 99
    assert rec.offer(buf, 0.0)
    assert rec.close()["frames"] == 1
    del rec
    gc.collect()
    assert int(buf.min()) == int(buf.max()) == 99
    buf[:] = 1  # still mapped, still writable
