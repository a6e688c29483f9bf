"""A real-tank service whose camera is a BioTracker that is not listening, or a Basler serial that is not
attached: the trial start is refused (409) with the reason in one line, and the trial stays queued."""

from __future__ import annotations

import os

import pytest

from server.client import ClientError
from tests.support.server_process import ServerProcess, fast_config, free_port

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

CORNERS = "10,10;500,10;500,500;10,500"


def basler_available() -> str | None:
    try:
        import pypylon.pylon  # noqa: F401
    except Exception as err:  # noqa: BLE001 - not installed or its libraries do not load
        return f"pypylon does not load: {err}"
    return None


@pytest.mark.parametrize("camera, reason", [
    (lambda: f"biotracker:127.0.0.1:{free_port()}", "BioTracker is not listening on 127.0.0.1:"),
    (lambda: "basler:99999999", "Basler camera 99999999 is not attached"),
], ids=["biotracker", "basler"])
def test_an_absent_pose_source_refuses_the_start_and_the_trial_stays_queued(tmp_path, camera, reason):
    if reason.startswith("Basler") and (why := basler_available()):
        pytest.skip(why)
    args = ("--camera", camera(), "--tank-corners", CORNERS, "--robot-udp", f"127.0.0.1:{free_port()}")
    env = {"PYLON_CAMEMU": os.environ.get("PYLON_CAMEMU", "1")}  # pylon's emulated camera is "attached"
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), tank="real", extra_args=args, env=env) \
            as srv, srv.client() as c:
        fish = c.register_fish("absent-1", arrived_on="2000-01-01")
        exp = c.create_experiment("absent", "fixed", trial_duration_s=10)
        tid = c.queue_trial(exp["id"], fish_id=fish["id"])["id"]
        with pytest.raises(ClientError) as e:
            c.start(tid)
        assert e.value.status == 409 and reason in e.value.detail and "\n" not in e.value.detail
        t = c.trial(tid)
        assert t["status"] == "queued" and t["started_at"] is None
        assert c.health()["running_trial_id"] is None
