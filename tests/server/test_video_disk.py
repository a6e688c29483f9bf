"""A data disk that fills during a camera trial stops the video, never the track (docs/video.md, "Disk"):
the service with the write-refusing layer of tests/support/faults preloaded (every write under the data folder
fails with ENOSPC while a flag file exists), a simulated tank tracked from its rendered camera. While
the disk is full, GET /api/health says the video has stopped and why; the trial ends completed, its
track whole, and its video plays up to the moment the disk filled. Also: the start of a camera trial
whose expected video the disk cannot hold is refused with 409 and the figures."""

from __future__ import annotations

import subprocess

import pytest

pytest.importorskip("av", reason="PyAV is not installed (pip install -e .)")

from controller.tracks import read_track  # noqa: E402
from server.client import ClientError  # noqa: E402
from tests.support import http
from tests.support.faults import build_full_disk, full_disk_env  # noqa: E402
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.slow]  # starts real `tankside serve` processes (or PostgreSQL); about 25 s, mostly waiting


# The lid and the box go early: the trials' seeds are drawn afresh, and a fish that stays in the box would
# stretch a trial at speed 2 past its wait (with the default 180 s + 180 s, up to 3 min of wall time; seen
# once as "trial 1 is still running after 120 s", the fish still in the box at 243 s).
EARLY_LID_AND_BOX = {"lid_prompt_after_s": 3.0, "box_prompt_after_s": 3.0}


def _trial(c, duration_s: float) -> dict:
    f = c.register_fish(unique("fish"), arrived_on="2000-01-01")
    e = c.create_experiment(unique("exp"), "fixed", trial_duration_s=duration_s)
    (t,) = c.queue_batch(e["id"], fish_ids=[f["id"]])
    return t


def test_a_disk_that_fills_stops_the_video_not_the_track(tmp_path):
    try:
        lib = build_full_disk(tmp_path)
    except RuntimeError as err:
        pytest.skip(str(err))
    data, flag = tmp_path / "data", tmp_path / "disk-full"
    (data / "tracks").mkdir(parents=True)  # the layer resolves its folder when the process starts
    cfg = fast_config(tmp_path, acclimatisation_s=1.0, trial_duration_s=8.0, **EARLY_LID_AND_BOX)
    with ServerProcess(data, config=cfg, speed=2.0, env=full_disk_env(lib, data / "tracks", flag),
                       extra_args=("--db", f"sqlite:///{tmp_path / 'db.sqlite'}")) as srv, srv.client() as c:
        c.create_tank("cam", kind="sim", tracking="camera", config={"camera": {"resolution_px": 256}})
        t = _trial(c, 8.0)
        c.start(t["id"], tank="cam")
        times = wait_for(lambda: next(iter((data / "tracks").glob("*.video-t.txt")), None), 20, "the video")
        wait_for(lambda: len(times.read_text().splitlines()) > 50, 30, "2 s of video")
        flag.touch()
        try:
            health = wait_for(lambda: (h := http.get(srv.url + "/api/health?tank=cam", timeout=5).json())["video"]
                              and h["video"]["stopped"] and h, 20, "the health to say the video stopped")
            assert health["video"]["recording"] is False and "No space" in health["video"]["stopped"], health
        finally:
            flag.unlink(missing_ok=True)
        done = c.wait(t["id"], timeout_s=120)
        assert done["status"] == "completed", done  # the track held its steps and wrote them afterwards
        track_file = tmp_path / "t.hdf5"
        track_file.write_bytes(http.get(f"{srv.url}/api/trials/{t['id']}/track", timeout=20).content)
        track = read_track(track_file)
        index = c.get(f"/api/trials/{t['id']}/video/index")
        assert index["stopped"] and "No space" in index["stopped"]
        assert 50 <= index["frames"] < track.n_steps  # the frames up to the full disk, not after
        assert done["video_available"]


def test_a_disk_that_cannot_hold_the_expected_video_refuses_the_start_with_the_figures(tmp_path):
    """A real small disk: a 24 MB tmpfs as the data folder (where the test may mount one; else skipped)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", str(disk)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode(errors='replace').strip()[:200]}")
    try:
        cfg = fast_config(tmp_path, acclimatisation_s=1.0, trial_duration_s=8.0, **EARLY_LID_AND_BOX)
        with ServerProcess(disk / "data", config=cfg, speed=2.0,
                           extra_args=("--db", f"sqlite:///{tmp_path / 'db.sqlite'}")) as srv, srv.client() as c:
            c.create_tank("big", kind="sim", tracking="camera", config={"camera": {"resolution_px": 2040}})
            t = _trial(c, 600.0)  # 10 minutes at 2040 px: a budget of 200 MB and more, on 24 MB
            with pytest.raises(ClientError) as e:
                c.start(t["id"], tank="big")
            assert e.value.status == 409 and "MB expected" in e.value.detail and "MB free" in e.value.detail, e.value.detail
            assert "\n" not in e.value.detail and c.trial(t["id"])["status"] == "queued"
            short = _trial(c, 5.0)  # a short trial's video fits: it starts
            c.create_tank("small", kind="sim", tracking="camera", config={"camera": {"resolution_px": 256}})
            c.start(short["id"], tank="small")
            assert c.wait(short["id"], timeout_s=120)["video_available"]
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)
