"""A whole experiment through the headless client against a real service process: register fish,
set up an experiment, queue a batch, run several short simulated trials at high speed, enter body sizes;
check alternation, body sizes, summaries, tracks and the live stream; and the `tankside client` commands."""

from __future__ import annotations

import json
import subprocess
import threading

import pytest

from server.cli import main
from controller.tracks import read_track
from server.client import TanksideClient
from tests.support.server_process import ServerProcess, fast_config

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

N_TRIALS = 5


def test_a_whole_experiment_through_the_client(tmp_path, capsys):
    def cli(url: str, *args: str) -> subprocess.CompletedProcess:
        """`tankside client ...` in this process (the real command code; saves an interpreter start)."""
        capsys.readouterr()
        rc = main(["client", "--url", url, *args])
        out = capsys.readouterr()
        return subprocess.CompletedProcess(args, rc, out.out, out.err)

    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), speed=100) as srv:
        c = srv.client()
        # the day starts: fish arrive from the holding tank
        fish = [c.register_fish(f"G-{i:03d}", holding_tank="H1", sex="female", arrived_on=f"2026-12-0{i + 1}")
                for i in range(N_TRIALS + 1)]
        assert [f["id"] for f in c.list_fish(due=True)] == [f["id"] for f in fish]
        exp = c.create_experiment("experiment 1: competent vs fixed", "fixed", trial_duration_s=20)
        trials = c.queue_batch(exp["id"], count=N_TRIALS)
        assert [t["mode"] for t in trials] == ["competent", "fixed"] * (N_TRIALS // 2) + ["competent"]
        assert [t["fish_id"] for t in trials] == [f["id"] for f in fish[:N_TRIALS]]  # oldest arrival first
        assert [f["id"] for f in c.list_fish(due=True)] == [fish[-1]["id"]]

        # the live stream, listened to for the whole day
        messages: list[dict] = []
        ended: set[int] = set()
        ready = threading.Event()

        def listen():
            with TanksideClient(srv.url) as lc:
                for m in lc.stream(timeout_s=300):
                    messages.append(m)
                    ready.set()
                    if m["type"] == "trial" and m["trial"]["status"] not in ("queued", "running"):
                        ended.add(m["trial"]["id"])
                        if len(ended) == N_TRIALS:
                            return

        listener = threading.Thread(target=listen, daemon=True)
        listener.start()
        assert ready.wait(20)

        for i, t in enumerate(trials):
            c.start(t["id"])
            if i == N_TRIALS - 1:
                done = c.stop(t["id"])  # the last one ends early: kept and analysed
            else:
                done = c.wait(t["id"], timeout_s=120)
            c.add_body_size(t["fish_id"], 15.0 + i)
            assert done["summary"]["mode"] == t["mode"]
        listener.join(60)
        assert not listener.is_alive(), "the stream did not report every trial's end"

        # alternation and counts
        final = c.trials(experiment_id=exp["id"])
        assert [t["status"] for t in final] == ["completed"] * (N_TRIALS - 1) + ["stopped"]
        assert [t["mode"] for t in final] == [t["mode"] for t in trials]
        e = c.experiment(exp["id"])
        assert e["counts"] == {"competent": {"completed": 2, "stopped": 1}, "fixed": {"completed": 2}}
        assert e["next_mode"] == "fixed"
        # body sizes
        for i, t in enumerate(final):
            assert [s["standard_length_mm"] for s in c.body_sizes(t["fish_id"])] == [15.0 + i]
            assert c.fish(t["fish_id"])["standard_length_mm"] == 15.0 + i
        # summaries and tracks
        for t in final:
            s = t["summary"]
            assert s["mode"] == t["mode"] and s["follow_count"] >= 0
            if t["status"] == "completed":  # (the stopped one may have ended before its trial clock ran)
                assert abs(s["duration_s"] - 20.0) < 0.1 and 0 <= s["avoidance_mean"] <= 1
                assert t["prompts"][0]["kind"] == "door_opened" and t["prompts"][0]["acknowledged"]
            track = read_track(c.download_track(t["id"], tmp_path / f"trial-{t['id']}.hdf5"))
            assert track.params["mode"] == t["mode"] and int(track.params["seed"]) == t["seed"]
            assert track.robot is not None and track.n_steps > 20 * 25 * (t["status"] == "completed")
        # the live stream saw each trial start and end, with its telemetry
        for t in final:
            mine = [m for m in messages if m.get("trial_id") == t["id"] or m.get("trial", {}).get("id") == t["id"]]
            statuses = [m["trial"]["status"] for m in mine if m["type"] == "trial"]
            assert statuses[0] == "running" and statuses[-1] == t["status"]
            assert any(m["type"] == "telemetry" for m in mine)
            if t["status"] == "completed":
                assert any(m["type"] == "prompt" for m in mine)
        assert messages[0]["type"] == "hello"

        # the same through `tankside client`
        r = cli(srv.url, "experiment", str(exp["id"]))
        assert r.returncode == 0 and json.loads(r.stdout)["counts"] == e["counts"]
        r = cli(srv.url, "track", str(final[0]["id"]), "-o", str(tmp_path / "cli.hdf5"))
        assert r.returncode == 0 and read_track(tmp_path / "cli.hdf5").n_steps > 0
        r = cli(srv.url, "fish-add", fish[0]["tag"])
        assert r.returncode == 2 and "409" in r.stderr and "already registered" in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        c.close()
