"""Video as the trial's primary record (docs/video.md), through the real service with a simulated tank
tracked from its rendered camera: every camera trial records its video beside the track file; the video
decodes and its frames are the track's frames less the dropped ones; its index is on the track's clock;
it is served with range requests; a tank's record_video false and a tank tracked from the truth have
none (404 with the reason); an unknown codec is 422; a SIGKILL of the trial's worker and its encoder
process leaves a file that plays up to at most 2 s before the kill; `tankside retrack` gives the live
track back and refuses bad input with one line and exit 2."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

av = pytest.importorskip("av", reason="PyAV is not installed (pip install -e .)")

from controller.tracks import read_track  # noqa: E402
from server.client import ClientError  # noqa: E402
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for  # noqa: E402

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)

RESOLUTION_PX = 384


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("video")
    # the lid and the box go early, so a fish that stays in the box does not stretch a trial past the
    # wait of run_trial (at the default 180 s + 180 s a trial at speed 2 could take over 3 min of wall time)
    cfg = fast_config(tmp, acclimatisation_s=1.0, trial_duration_s=5.0, lid_prompt_after_s=4.0,
                      box_prompt_after_s=8.0)
    with ServerProcess(tmp / "data", config=cfg, speed=2.0) as s:
        yield s


@pytest.fixture
def c(srv):
    with srv.client() as client:
        yield client


def ensure_tank(c, name: str, **fields) -> dict:
    have = {t["name"] for t in c.tanks()}
    return c.get(f"/api/tanks/{name}") if name in have else c.create_tank(name, **fields)


def camera_tank(c, name: str = "cam", **fields) -> dict:
    return ensure_tank(c, name, kind="sim", tracking="camera",
                       config={"camera": {"resolution_px": RESOLUTION_PX}}, **fields)


def one_trial(c, duration_s: float = 5.0) -> dict:
    f = c.register_fish(unique("fish"), arrived_on="2000-01-01")
    e = c.create_experiment(unique("exp"), "fixed", trial_duration_s=duration_s)
    (t,) = c.queue_batch(e["id"], fish_ids=[f["id"]])
    return t


def run_trial(c, tank: str, duration_s: float = 5.0) -> dict:
    t = one_trial(c, duration_s)
    c.start(t["id"], tank=tank)
    return c.wait(t["id"], timeout_s=120)


def decoded_times_s(data: bytes, tmp: Path) -> list[float]:
    path = tmp / "got.mp4"
    path.write_bytes(data)
    with av.open(str(path)) as f:
        return [float(fr.time) for fr in f.decode(f.streams.video[0])]


def test_a_camera_trial_records_its_video_on_the_tracks_clock_and_serves_it_with_ranges(srv, c, tmp_path):
    camera_tank(c)
    done = run_trial(c, "cam")
    assert done["status"] == "completed", done
    assert done["video_available"] is True and done["track_available"] is True
    tid = done["id"]
    index = c.get(f"/api/trials/{tid}/video/index")
    track_file = tmp_path / "t.hdf5"
    track_file.write_bytes(http.get(f"{srv.url}/api/trials/{tid}/track", timeout=20).content)
    track = read_track(track_file)
    track_t = np.asarray(track.tankside["t_s"])
    # every step's frame was either encoded or dropped (and counted)
    assert index["frames"] + index["dropped"] == len(track_t), (index["frames"], index["dropped"], len(track_t))
    # how many are dropped depends on the machine's load (the encoder runs at nice 10 and never holds up the
    # step; benchmarks/bench_control_step.py shows the share): here only that frames were encoded
    assert index["frames"] > 0 and index["fps"] == pytest.approx(25.0)
    t_s = np.asarray(index["t_s"])
    assert len(t_s) == index["frames"] and np.all(np.diff(t_s) > 0)
    nearest = np.abs(track_t[np.searchsorted(track_t, t_s).clip(0, len(track_t) - 1)] - t_s)
    assert nearest.max() < 1e-3  # each frame's time is one of the track's step times
    # the whole file, decoded: the same frames at the same times (the video's clock is the track's)
    r = http.get(f"{srv.url}/api/trials/{tid}/video", timeout=30)
    assert r.status_code == 200 and r.headers["content-type"] == "video/mp4"
    assert r.headers.get("accept-ranges") == "bytes"
    times = decoded_times_s(r.content, tmp_path)
    assert len(times) == index["frames"]
    assert np.allclose(times, t_s, atol=1e-3)
    # a range request, as a browser's seek makes it
    part = http.get(f"{srv.url}/api/trials/{tid}/video", headers={"Range": "bytes=100-1099"}, timeout=30)
    assert part.status_code == 206 and part.content == r.content[100:1100]
    assert part.headers["content-range"] == f"bytes 100-1099/{len(r.content)}"


def test_no_video_without_a_camera_or_with_recording_off_is_404_with_the_reason(c):
    camera_tank(c, "cam-off", record_video=False)
    off = run_trial(c, "cam-off", duration_s=2.0)
    assert off["status"] == "completed" and off["video_available"] is False
    with pytest.raises(ClientError) as e:
        c.get(f"/api/trials/{off['id']}/video")
    assert e.value.status == 404 and "record_video" in e.value.detail
    truth = run_trial(c, "default", duration_s=2.0)  # the default tank: tracked from the simulation's truth
    assert truth["video_available"] is False
    for path in ("video", "video/index"):
        with pytest.raises(ClientError) as e:
            c.get(f"/api/trials/{truth['id']}/{path}")
        assert e.value.status == 404 and "no video" in e.value.detail
    queued = one_trial(c)
    with pytest.raises(ClientError) as e:
        c.get(f"/api/trials/{queued['id']}/video")
    assert e.value.status == 404 and "has not run" in e.value.detail


def test_video_settings_are_checked_an_unknown_codec_is_422_with_the_reason(c):
    with pytest.raises(ClientError) as e:
        c.create_tank(unique("badcodec"), kind="sim", tracking="camera", video={"codec": "divx"})
    assert e.value.status == 422 and "codec" in e.value.detail and "h264" in e.value.detail
    with pytest.raises(ClientError) as e:
        c.create_tank(unique("badq"), kind="sim", tracking="camera", video={"quality": 99})
    assert e.value.status == 422 and "quality" in e.value.detail
    name = unique("vp9")
    t = c.create_tank(name, kind="sim", tracking="camera", video={"codec": "vp9", "quality": 40})
    assert t["video"] == {"codec": "vp9", "quality": 40} and t["record_video"] is True
    with pytest.raises(ClientError) as e:
        c.request("PATCH", f"/api/tanks/{name}", json={"video": {"codec": "mpeg1"}})
    assert e.value.status == 422 and "codec" in e.value.detail


def _descendants(pid: int) -> list[int]:
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for k in kids.get(p, []):
            out.append(k)
            todo.append(k)
    return out


def _writer_of(pid_root: int, path: Path) -> int | None:
    """The process (under the service) that has ``path`` open: the trial's worker."""
    for p in _descendants(pid_root):
        try:
            for fd in os.listdir(f"/proc/{p}/fd"):
                if os.readlink(f"/proc/{p}/fd/{fd}") == str(path):
                    return p
        except OSError:
            continue
    return None


def test_a_sigkill_of_the_worker_and_its_encoder_leaves_a_video_that_plays_up_to_2_s_before_the_kill(srv, c, tmp_path):
    camera_tank(c)
    t = one_trial(c, duration_s=60.0)
    c.start(t["id"], tank="cam")
    video = None
    try:
        track_rel = wait_for(lambda: c.trial(t["id"]).get("status") == "running" and t, 20, "the start")
        assert track_rel
        tracks = srv.data_dir / "tracks"
        video = wait_for(lambda: next(iter(tracks.glob(f"trial-{t['id']:05d}-*.mp4")), None), 20, "the video file")
        times = video.with_name(video.stem + ".video-t.txt")
        wait_for(lambda: times.is_file() and len(times.read_text().splitlines()) > 25 * 6, 60, "6 s of video")
        encoder = _writer_of(srv.proc.pid, video.resolve())
        assert encoder is not None, "the encoder process that writes the video"
        worker = int(Path(f"/proc/{encoder}/stat").read_text().rsplit(")", 1)[1].split()[1])
        # the worst case: the trial's worker and its encoder die at once, nobody closes the file
        os.kill(worker, signal.SIGKILL)
        os.kill(encoder, signal.SIGKILL)
        lines = times.read_text().splitlines()
        killed_at_s = float(lines[-1].split()[0])  # the last frame handed to the encoder before the kill
    except BaseException:
        c.abort(t["id"])
        raise
    ended = c.wait(t["id"], timeout_s=60)
    assert ended["status"] != "running" and ended["video_available"] is True
    index = c.get(f"/api/trials/{t['id']}/video/index")
    assert index["finished"] is True and "killed" in (index["stopped"] or "")
    r = http.get(f"{srv.url}/api/trials/{t['id']}/video", timeout=30)
    times_s = decoded_times_s(r.content, tmp_path)
    assert len(times_s) == index["frames"] and np.allclose(times_s, index["t_s"], atol=1e-3)
    assert times_s[-1] >= killed_at_s - 2.0, (times_s[-1], killed_at_s)
    print(f"SIGKILL at t = {killed_at_s:.2f} s: the video plays up to {times_s[-1]:.2f} s "
          f"({killed_at_s - times_s[-1]:.2f} s before)")


def retrack_cli(*args: str):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "server.cli", "retrack", *args], capture_output=True, text=True,
                          timeout=600, env={**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", "")})


def test_retrack_of_a_stored_video_gives_back_the_live_track(srv, c, tmp_path):
    camera_tank(c)
    done = run_trial(c, "cam")
    assert done["video_available"], done
    out = tmp_path / "again.hdf5"
    p = retrack_cli("--data", str(srv.data_dir), "--trial", str(done["id"]), "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "re-tracking trial" in p.stderr  # the progress bar
    live_file = tmp_path / "live.hdf5"
    live_file.write_bytes(http.get(f"{srv.url}/api/trials/{done['id']}/track", timeout=20).content)
    from controller.video.retrack import fish_distance_cm

    live, again = read_track(live_file), read_track(out)
    assert again.n_steps == live.n_steps and again.frequency_hz == live.frequency_hz
    d = fish_distance_cm(live, again)
    assert d is not None and d < 0.5, d
    assert f"median {d:.3f} cm" in p.stderr
    seen = ~np.isnan(again.fish[0].positions[:, 0])
    # the fish is found in (almost) every frame the video has (a dropped frame has no picture to re-track)
    index = c.get(f"/api/trials/{done['id']}/video/index")
    step_t = np.asarray(live.tankside["t_s"])
    recorded = np.zeros(len(step_t), bool)
    recorded[np.searchsorted(step_t, np.asarray(index["t_s"]) - 1e-6).clip(0, len(step_t) - 1)] = True
    assert recorded.sum() == index["frames"] > 0
    assert seen[recorded].mean() > 0.9, (seen[recorded].mean(), index["dropped"])


def test_retrack_of_an_unknown_trial_or_one_without_video_is_one_line_and_exit_2(srv, c, tmp_path):
    out = str(tmp_path / "x.hdf5")
    p = retrack_cli("--data", str(srv.data_dir), "--trial", "999999", "--out", out)
    assert p.returncode == 2 and "trial 999999 not found" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    truth = run_trial(c, "default", duration_s=2.0)
    p = retrack_cli("--data", str(srv.data_dir), "--trial", str(truth["id"]), "--out", out)
    assert p.returncode == 2 and "no video" in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    p = retrack_cli("--data", str(tmp_path / "nowhere"), "--trial", "1", "--out", out)
    assert p.returncode == 2 and "no database" in p.stderr
    assert not Path(out).exists()


def test_the_experiment_archive_takes_videos_1_to_include_them(srv, c, tmp_path):
    import io
    import zipfile

    camera_tank(c)
    done = run_trial(c, "cam", duration_s=3.0)
    assert done["video_available"]
    url = f"{srv.url}/api/experiments/{done['experiment_id']}/archive"
    plain = zipfile.ZipFile(io.BytesIO(http.get(url, timeout=60).content)).namelist()
    assert any(n.startswith("tracks/") for n in plain) and not any(n.startswith("videos/") for n in plain)
    with_videos = zipfile.ZipFile(io.BytesIO(http.get(url + "?videos=1", timeout=60).content))
    names = [n for n in with_videos.namelist() if n.startswith("videos/")]
    assert {n.rsplit(".", 1)[-1] for n in names} >= {"mp4", "json", "txt", "png"}, names
    mp4 = next(n for n in names if n.endswith(".mp4"))
    (tmp_path / "v.mp4").write_bytes(with_videos.read(mp4))
    index = c.get(f"/api/trials/{done['id']}/video/index")
    assert len(decoded_times_s((tmp_path / "v.mp4").read_bytes(), tmp_path)) == index["frames"]


@pytest.mark.slow  # 20-35 s (a camera trial, then its re-track); the module 85-105 s
def test_a_retrack_from_the_service_runs_in_the_background_and_is_stored_beside_the_live_track(srv, c, tmp_path):
    """POST .../retrack: 202 with a job, a second one while it runs 409, progress in GET .../retracks, the
    result a second track file (the live one untouched) whose fish lies within 0.5 cm of the live track's;
    bad settings 422, no video 404."""
    camera_tank(c)
    done = run_trial(c, "cam")
    tid = done["id"]
    live_before = http.get(f"{srv.url}/api/trials/{tid}/track", timeout=20).content
    r = http.post(f"{srv.url}/api/trials/{tid}/retrack", json={}, timeout=20)
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["state"] == "tracking" and job["job_id"] == 1 and job["trial_id"] == tid
    with pytest.raises(ClientError) as e:
        c.post(f"/api/trials/{tid}/retrack")
    assert e.value.status == 409 and "is running" in e.value.detail
    seen_progress = []

    def finished():
        (j,) = c.get(f"/api/trials/{tid}/retracks")["retracks"]
        seen_progress.append(j["frames_done"])
        return j if j["state"] != "tracking" else None

    j = wait_for(finished, 300, "the re-track to end")
    assert j["state"] == "done", f"the re-track failed: {j.get('error')} ({j})"
    assert j["result"]["fish_distance_median_cm"] < 0.5, j["result"]
    assert j["frames_done"] == j["result"]["frames"] > 0
    # the live track is untouched; the re-track is a file of its own beside it
    assert http.get(f"{srv.url}/api/trials/{tid}/track", timeout=20).content == live_before
    tracks = list((srv.data_dir / "tracks").glob(f"trial-{tid:05d}-*.retrack-1.hdf5"))
    assert len(tracks) == 1 and tracks[0].name == j["track_file"]
    again_file = tmp_path / "again.hdf5"
    again_file.write_bytes(http.get(f"{srv.url}/api/trials/{tid}/retracks/1/track", timeout=20).content)
    live_file = tmp_path / "live.hdf5"
    live_file.write_bytes(live_before)
    from controller.video.retrack import fish_distance_cm

    assert fish_distance_cm(read_track(live_file), read_track(again_file)) == pytest.approx(
        j["result"]["fish_distance_median_cm"])
    # its trace is on the live trace's clock, sample for sample
    live_trace = c.get(f"/api/trials/{tid}/trace")
    trace = c.get(f"/api/trials/{tid}/retracks/1/trace")
    assert trace["t_s"] == live_trace["t_s"]
    # where the video has a frame (the encoder drops frames it cannot take in time: counted, under load
    # many), the re-track sees the fish where the live track did
    index = c.get(f"/api/trials/{tid}/video/index")
    half_frame_s = 0.5 / index["fps"]  # a sample's own frame: the trace's samples are at step times
    recorded = [any(abs(t - f) <= half_frame_s for f in index["t_s"]) for t in trace["t_s"]]
    assert sum(recorded) > 0, index
    both = [(a, b) for a, b, r in zip(live_trace["fish_xy"], trace["fish_xy"], recorded) if a and b and r]
    assert len(both) > 0.9 * sum(1 for a, r in zip(live_trace["fish_xy"], recorded) if a and r), index["dropped"]
    # bad input: a setting that is not one, a trial without a video, a re-track that does not exist
    with pytest.raises(ClientError) as e:
        c.post(f"/api/trials/{tid}/retrack", {"tracking": {"treshold": 30}})
    assert e.value.status == 422 and "treshold" in e.value.detail and "unknown key" in e.value.detail
    with pytest.raises(ClientError) as e:
        c.post(f"/api/trials/{tid}/retrack", {"tracking": {"threshold": -1}})
    assert e.value.status == 422 and "threshold" in e.value.detail
    with pytest.raises(ClientError) as e:
        c.get(f"/api/trials/{tid}/retracks/7/trace")
    assert e.value.status == 404 and "no re-track 7" in e.value.detail
    truth = run_trial(c, "default", duration_s=2.0)
    with pytest.raises(ClientError) as e:
        c.post(f"/api/trials/{truth['id']}/retrack")
    assert e.value.status == 404 and "no video" in e.value.detail
    # a second re-track with other settings: job 2, the first kept
    r = http.post(f"{srv.url}/api/trials/{tid}/retrack", json={"tracking": {"threshold": 30}}, timeout=20)
    assert r.status_code == 202 and r.json()["job_id"] == 2 and r.json()["settings"] == {"threshold": 30}
    wait_for(lambda: all(x["state"] != "tracking" for x in c.get(f"/api/trials/{tid}/retracks")["retracks"]), 300,
             "the second re-track")
    jobs = c.get(f"/api/trials/{tid}/retracks")["retracks"]
    assert [x["job_id"] for x in jobs] == [1, 2] and all(x["state"] == "done" for x in jobs)
