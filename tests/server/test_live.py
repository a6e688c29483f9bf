"""The live stream against a real service: hello, then telemetry / events / prompts / trial messages in
the documented formats; a stalled client loses only its own (oldest) messages."""

from __future__ import annotations

import asyncio
import json
import socket

from websockets.sync.client import connect

import pytest

from controller.messages import Telemetry
from server.live import LiveClient, TelemetryHub
from tests.support.server_process import ServerProcess, fast_config, unique

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

LIVE_KEYS = {"tank", "running", "trial", "stage", "last", "trace", "pending_prompts", "geometry", "viewer_url"}
TELEMETRY_KEYS = {"type", "trial_id", "step", "t_s", "trial_time_s", "stage", "phase", "mode", "fish", "robot",
                  "target_cm", "carefulness", "avoidance_score", "follow_score", "quality"}
TRIAL_KEYS = {"id", "experiment_id", "fish_id", "fish_tag", "mode", "status", "queue_position", "created_at",
              "started_at", "ended_at", "track_available", "prompts", "events", "summary"}


def one_trial(client, duration_s: float = 20.0) -> dict:
    f = client.register_fish(unique("live"))
    e = client.create_experiment(unique("live"), "fixed", trial_duration_s=duration_s)
    return client.queue_trial(e["id"], fish_id=f["id"])


def read_until_trial_ends(ws, trial_id: int, timeout_s: float = 60.0) -> list[dict]:
    out = []
    while True:
        msg = json.loads(ws.recv(timeout=timeout_s))
        out.append(msg)
        if msg["type"] == "trial" and msg["trial"]["id"] == trial_id and msg["trial"]["status"] != "running":
            return out


def test_hello_then_the_trial_as_it_happens(client, server):
    t = one_trial(client)
    with connect(server.ws_url) as ws:
        hello = json.loads(ws.recv(timeout=10))
        assert hello["type"] == "hello" and LIVE_KEYS <= set(hello["live"])
        geo = hello["live"]["geometry"]
        assert geo["width_cm"] == 100 and len(geo["box_triangle"]) == 3 and len(geo["corner_targets"]) == 4
        assert geo["follow_threshold"] == 0.4
        client.start(t["id"])
        msgs = read_until_trial_ends(ws, t["id"])
    by_type: dict[str, list[dict]] = {}
    for m in msgs:
        by_type.setdefault(m["type"], []).append(m)
    assert by_type["trial"][0]["trial"]["status"] == "running" and TRIAL_KEYS <= set(by_type["trial"][0]["trial"])
    assert by_type["trial"][-1]["trial"]["status"] == "completed"
    tel = by_type["telemetry"]
    assert len(tel) >= 5
    for m in tel:
        assert set(m) == TELEMETRY_KEYS and m["trial_id"] == t["id"] and m["mode"] == t["mode"]
        assert m["stage"] in ("acclimatisation", "emergence", "trial", "ended")
        assert m["phase"] in ("milling", "approach", "lead", "stopped")
        assert set(m["fish"][0]) == {"x_cm", "y_cm", "heading_rad"} and set(m["robot"]) == {"x_cm", "y_cm", "heading_rad"}
    steps = [m["step"] for m in tel]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    assert tel[-1]["stage"] == "ended" and tel[-1]["trial_time_s"] is not None
    assert any(m["trial_time_s"] is None for m in tel[:1])  # before the trial clock
    events = [m["event"] for m in by_type["event"]]
    assert all(set(e) == {"t_s", "type", "text", "stage", "end_reason", "prompt_kind"} for e in events)
    acks = [e["prompt_kind"] for e in events if e["type"] == "ack"]
    prompted = [e["prompt_kind"] for e in events if e["type"] == "prompt"]
    assert acks[0] == "door_opened" and acks == prompted  # (lid and box too if the fish stayed in)
    assert all(e["prompt_kind"] is None for e in events if e["type"] not in ("prompt", "ack"))
    door = by_type["prompt"][0]
    assert door == {"type": "prompt", "trial_id": t["id"], "kind": "door_opened",
                    "text": "Open the door of the start box", "due_at_s": door["due_at_s"]}
    assert door["due_at_s"] == next(e["t_s"] for e in events if e["type"] == "prompt")
    # GET /api/live keeps the last trial, its last telemetry and its 5 Hz trace
    live = client.live()
    assert not live["running"] and live["trial"]["id"] == t["id"] and live["last"]["stage"] == "ended"
    trace = live["trace"]
    assert len(trace["t_s"]) >= 10 and trace["stage"][-1] == "ended"
    ts = trace["t_s"][:-1]  # (the last point is the trial's end, whenever it falls)
    assert min(b - a for a, b in zip(ts, ts[1:])) >= 0.2 - 1e-6
    # GET /api/meta names everything the stream sent, in the one vocabulary the panel uses
    meta = client.get("/api/meta")
    assert list(trace) == meta["trace_fields"] and meta["trace_interval_s"] == 0.2
    assert {m["stage"] for m in tel} <= set(meta["stages"]) and {m["phase"] for m in tel} <= set(meta["phases"])
    assert t["mode"] in meta["modes"] and meta["modes"][0] == "competent" and "fixed" in meta["control_modes"]
    assert set(meta["modes"]) == {"competent", *meta["control_modes"]}
    assert done_status(by_type) in meta["finished_statuses"] and set(meta["finished_statuses"]) < set(meta["statuses"])
    assert {"kind": door["kind"], "text": door["text"], "done": "Door opened"} in meta["prompts"]
    assert meta["geometry"] == geo
    assert meta["tank_kinds"] == ["sim", "sim-manual", "real"] and meta["tracking_kinds"] == ["truth", "camera"]


def done_status(by_type: dict) -> str:
    return by_type["trial"][-1]["trial"]["status"]


def stalled_connection(url: str):
    """A client that reads the hello and then nothing: tiny receive buffer, frames queue of one, no
    compression (compressed, a few thousand telemetry messages fit into the socket buffers)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connecting: the window stays small
    sock.connect(("127.0.0.1", int(url.rsplit(":", 1)[1].split("/")[0])))
    return connect(url, sock=sock, max_queue=1, compression=None)


def test_a_stalled_client_loses_only_its_own_oldest_messages(tmp_path):
    # thousands of telemetry messages (100 x real time, up to 10000 a second) so that the stalled client's
    # buffers (socket send buffer 256 KiB, see server/commands.py, + 256 queued messages: ~1500 messages)
    # overflow soon. The paced runner steps in bursts: at most one message per 1/telemetry-hz of wall time
    # inside a burst, so at 1000 a second a fast step gave only a few hundred messages a second.
    srv = ServerProcess(tmp_path / "data", config=fast_config(tmp_path), speed=100,
                        extra_args=("--telemetry-hz", "10000"))
    with srv, srv.client() as c:
        t = one_trial(c, duration_s=300.0)
        stalled = stalled_connection(srv.ws_url)
        assert json.loads(stalled.recv(timeout=10))["type"] == "hello"
        with connect(srv.ws_url, max_queue=None) as healthy:
            assert json.loads(healthy.recv(timeout=10))["type"] == "hello"
            c.start(t["id"])
            good = read_until_trial_ends(healthy, t["id"])
        assert c.trial(t["id"])["status"] == "completed"
        late = read_until_trial_ends(stalled, t["id"])  # now drain the stalled one
        stalled.close()

    def steps(msgs):
        return [m["step"] for m in msgs if m["type"] == "telemetry"]

    def max_gap(s):
        return max(b - a for a, b in zip(s, s[1:]))

    good_steps, late_steps = steps(good), steps(late)
    # the healthy client saw the whole trial, to its last step
    assert good[-1]["trial"]["status"] == "completed" and good_steps[-1] == late_steps[-1]
    # the stalled one kept its newest messages (the end) but lost a long run of old ones
    assert len(good_steps) > 2000, f"too few messages to overflow the stalled client: {len(good_steps)}"
    assert len(late_steps) < len(good_steps), (len(late_steps), len(good_steps))
    assert max_gap(late_steps) > max(256, max_gap(good_steps))  # more than its whole queue in one run


def _telemetry(step: int) -> Telemetry:
    return Telemetry(trial_id=1, step=step, t_s=step * 0.04, trial_time_s=None, stage="acclimatisation",
                     phase="milling", mode="competent", fish=[None], robot=None, target_cm=None, carefulness=None,
                     avoidance_score=None, follow_score=None, quality=1.0)


def test_the_hub_drops_the_oldest_message_of_a_full_queue():
    async def scenario():
        hub = TelemetryHub(queue_size=3)
        slow, fast = hub.connect(), hub.connect()
        seen = []
        for i in range(5):
            hub.publish_telemetry(_telemetry(i))
            seen.append(json.loads(await fast.queue.get())["step"])
        kept = [json.loads(slow.queue.get_nowait())["step"] for _ in range(slow.queue.qsize())]
        return seen, kept, slow.dropped, fast.dropped, hub.last

    seen, kept, dropped_slow, dropped_fast, last = asyncio.run(scenario())
    assert seen == [0, 1, 2, 3, 4] and dropped_fast == 0
    assert kept == [2, 3, 4] and dropped_slow == 2  # the two oldest went
    assert last == _telemetry(4).to_json() and last["type"] == "telemetry" and last["step"] == 4


def test_subscribers_get_every_telemetry_message_and_a_failing_one_does_not_stop_the_others():
    hub = TelemetryHub()
    got = []

    def broken(_tel):
        raise RuntimeError("viewer gone")

    hub.subscribers += [broken, got.append]
    for i in range(3):
        hub.publish_telemetry(_telemetry(i))
    assert [m["step"] for m in got] == [0, 1, 2]
    assert isinstance(LiveClient().queue, asyncio.Queue)
