"""The worker's health report reads the capabilities every World declares (controller/world.py), so a
world that tells tracking or a link is reported, and one that tells nothing gives None, probed for nothing."""

from __future__ import annotations

from controller.health import Latency, LinkState, TrackingState
from server.tank.worker import gives_pictures, tank_health
from tests.support.scripted_world import ScriptedWorld


class TellingWorld(ScriptedWorld):
    """A scripted world that tells a link, a latency and tracking counters."""

    def link_state(self):
        return LinkState(address="robot:1", connected=True, last_report_age_s=0.1, rtt_s=0.01, datagrams_sent=4,
                         held=False)

    def latency(self):
        return Latency(3, 0.05, 0.07)

    def tracking_state(self):
        return TrackingState(frames=10, frames_lost=2, predicted=0, identity_confidence=0.3, quality=0.9,
                             lost_now=False)


def test_the_health_report_is_what_the_world_tells():
    h = tank_health(TellingWorld(lambda t, w: (0.0, 0.0)))
    assert h.link.address == "robot:1" and h.latency.n == 3
    assert h.tracking.frames == 10 and h.tracking.poor is True  # identity confidence 0.3 < 0.5
    shown = h.to_json("t")
    assert shown["link"]["address"] == "robot:1" and shown["latency"]["latency_n"] == 3
    assert shown["tracking"]["poor"] is True and "video" not in shown["tracking"]
    quiet = tank_health(ScriptedWorld(lambda t, w: (0.0, 0.0)))
    assert (quiet.link, quiet.latency, quiet.tracking, quiet.track) == (None, None, None, None)


def test_pictures_come_from_worlds_that_declare_a_camera():
    w = ScriptedWorld(lambda t, w: (0.0, 0.0))
    assert not gives_pictures(w, 5.0)
    w.has_camera = True
    assert gives_pictures(w, 5.0) and not gives_pictures(w, 0.0)
