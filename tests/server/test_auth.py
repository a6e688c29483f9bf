"""Access: loopback by default; another address only with a token, and then every changing request
needs 'Authorization: Bearer <token>', and by default reads too (the health check and the API document
stay open)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from server.settings import Settings, SettingsError
from tests.support import http
from tests.support.server_process import TOKEN, ServerProcess, fast_config

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


@pytest.fixture(scope="module")
def guarded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("auth")
    with ServerProcess(folder / "data", config=fast_config(folder), host="0.0.0.0", token=TOKEN) as srv:
        yield srv


def test_another_address_without_a_token_refuses_to_start(tmp_path):
    r = subprocess.run([sys.executable, "-m", "server.cli", "serve", "--host", "0.0.0.0", "--port", "0",
                        "--data", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "refusing to listen on 0.0.0.0" in r.stderr and "token" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "tankside.sqlite").exists()  # nothing was started
    for host in ("192.168.0.10", "::"):
        with pytest.raises(SettingsError, match="needs a token"):
            Settings(host=host).check()
    assert Settings(host="127.0.0.1").check().token is None
    with pytest.raises(SettingsError, match="at least 8"):
        Settings(host="0.0.0.0", token="short").check()


def test_reads_need_the_token_beyond_loopback(guarded):
    assert http.get(guarded.url + "/api/health").json()["auth"] is True
    assert http.get(guarded.url + "/api/fish").status_code == 401
    assert http.get(guarded.url + "/api/live").status_code == 401
    auth = {"Authorization": f"Bearer {TOKEN}"}
    assert http.get(guarded.url + "/api/fish", headers=auth).status_code == 200
    assert http.get(guarded.url + "/api/live", headers=auth).status_code == 200
    paths = http.get(guarded.url + "/openapi.json").json()["paths"]
    assert {"/api/fish", "/api/experiments/{experiment_id}/trials/batch", "/api/trials/{trial_id}/events",
            "/api/trials/{trial_id}/track", "/api/live", "/api/health"} <= set(paths)


def test_reads_can_be_opened_beyond_loopback(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), host="0.0.0.0", token=TOKEN,
                       extra_args=("--no-reads-need-token",)) as srv:
        assert http.get(srv.url + "/api/fish").status_code == 200
        assert http.post(srv.url + "/api/fish", json={"tag": "x"}).status_code == 401


@pytest.mark.parametrize("header", [None, "Bearer wrong-token-xyz", TOKEN, f"Basic {TOKEN}"])
def test_changes_need_the_token(guarded, header):
    headers = {"Authorization": header} if header else {}
    read = {"Authorization": f"Bearer {TOKEN}"}
    before = http.get(guarded.url + "/api/fish", headers=read).json()
    for method, path, body in (("POST", "/api/fish", {"tag": "intruder"}),
                               ("POST", "/api/experiments", {"name": "x", "control_mode": "fixed"}),
                               ("PATCH", "/api/fish/1", {"notes": "x"}),
                               ("DELETE", "/api/fish/1", None),
                               ("POST", "/api/trials/1/start", None)):
        r = http.request(method, guarded.url + path, json=body, headers=headers)
        assert r.status_code == 401, (method, path)
        assert "Authorization: Bearer" in r.json()["detail"]
    assert http.get(guarded.url + "/api/fish", headers=read).json() == before  # refused requests changed nothing


def test_with_the_token_everything_works(guarded):
    with guarded.client(token=TOKEN) as c:
        f = c.register_fish("authorised")
        e = c.create_experiment("with token", "fixed", trial_duration_s=20)
        t = c.queue_trial(e["id"], fish_id=f["id"])
        c.start(t["id"])
        assert c.wait(t["id"], timeout_s=120)["status"] == "completed"
        assert c.add_body_size(f["id"], 22.0)["standard_length_mm"] == 22.0
