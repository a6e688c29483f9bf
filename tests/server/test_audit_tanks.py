"""Tank changes are audited as tank changes with the tank's name, and the Origin check compares the
scheme too (issue 22, 9), through a real service."""

from __future__ import annotations

import pytest

from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("audit-tanks")
    with ServerProcess(tmp / "data", config=fast_config(tmp)) as s:
        yield s


def test_tank_create_edit_and_estop_are_audited_with_the_tanks_name(srv):
    name = unique("aud")
    assert http.post(srv.url + "/api/tanks", json={"name": name, "kind": "sim"}).status_code == 201
    assert http.patch(srv.url + f"/api/tanks/{name}", json={"description": "left bench"}).status_code == 200
    assert http.post(srv.url + f"/api/tanks/{name}/estop").status_code == 200

    def entries():
        got = [e for e in http.get(srv.url + "/api/audit").json() if e["resource"] == "tank"
               and e["path"].startswith(f"/api/tanks/{name}")]
        return got if len(got) == 3 else None

    got = wait_for(entries, 20, "the three tank entries")
    assert sorted(e["action"] for e in got) == ["create", "edit", "estop"], got
    assert all(e["path"].split("/")[3] == name for e in got), got


def test_the_origin_check_compares_the_scheme(srv):
    host = f"127.0.0.1:{srv.port}"
    own = http.post(srv.url + "/api/fish", json={"tag": unique("o")}, headers={"Origin": f"http://{host}"})
    assert own.status_code == 201, own.text
    other = http.post(srv.url + "/api/fish", json={"tag": unique("o")}, headers={"Origin": f"https://{host}"})
    assert other.status_code == 403 and "https://" in other.text, other.text
