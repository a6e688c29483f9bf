"""The tank's health records (controller/health.py): the JSON the live page reads, and when it warns."""

from __future__ import annotations

from controller.health import Latency, LinkState, TrackingState
from controller.messages import TankHealth


def tracking(**kw) -> TrackingState:
    base = dict(frames=100, frames_lost=2, predicted=0, identity_confidence=0.9, quality=0.8, lost_now=False)
    return TrackingState(**(base | kw))


def test_tracking_is_poor_when_a_frame_is_lost_or_quality_or_identity_is_below_a_half():
    assert not tracking().poor
    assert tracking(lost_now=True).poor
    assert tracking(quality=0.49).poor and not tracking(quality=0.5).poor
    assert tracking(identity_confidence=0.2).poor
    assert not tracking(quality=None, identity_confidence=None).poor  # nothing tracked yet: no warning


def test_the_health_message_keeps_the_documented_json():
    link = LinkState(address="10.0.0.2:9000", connected=True, last_report_age_s=0.04, rtt_s=0.012,
                     datagrams_sent=250, held=False)
    msg = TankHealth(link, Latency(25, 0.031, 0.052), tracking(quality=0.3), {"problem": None}, {"frames": 7})
    assert msg.to_json("t1") == {
        "type": "health", "tank": "t1",
        "link": {"address": "10.0.0.2:9000", "connected": True, "last_report_age_s": 0.04, "rtt_s": 0.012,
                 "datagrams_sent": 250, "held": False},
        "latency": {"latency_n": 25, "latency_median_s": 0.031, "latency_p99_s": 0.052},
        "tracking": {"frames": 100, "frames_lost": 2, "predicted": 0, "identity_confidence": 0.9, "quality": 0.3,
                     "lost_now": False, "poor": True, "video": {"frames": 7}},
        "track": {"problem": None},
    }
    bare = TankHealth(None, None, None).to_json("sim")
    assert (bare["link"], bare["latency"], bare["tracking"], bare["track"]) == (None, None, None, None)
