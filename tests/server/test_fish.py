"""/api/fish against a real service process: registration, due fish, updates, deletion, body sizes."""

from __future__ import annotations

import pytest

from server.client import ClientError
from tests.support import http
from tests.support.server_process import unique

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


def status_of(fn, *args, **kw) -> tuple[int, str]:
    with pytest.raises(ClientError) as e:
        fn(*args, **kw)
    return e.value.status, e.value.detail


def test_register_and_read_back(client):
    tag = unique("F")
    f = client.register_fish(tag, holding_tank="H2", sex="female", arrived_on="2026-11-30", notes="calm")
    assert f["id"] > 0 and f["tag"] == tag and f["holding_tank"] == "H2" and f["sex"] == "female"
    assert f["arrived_on"] == "2026-11-30" and f["created_at"].endswith("Z")
    assert f["trial_id"] is None and f["standard_length_mm"] is None
    assert client.fish(f["id"]) == f
    assert any(x["id"] == f["id"] for x in client.list_fish())


def test_a_tag_is_unique_and_a_failed_request_changes_nothing(client):
    tag = unique("dup")
    client.register_fish(tag)
    before = client.list_fish()
    assert status_of(client.register_fish, tag, holding_tank="other")[0] == 409
    assert client.list_fish() == before


def test_validation_errors_name_the_field(server):
    r = http.post(server.url + "/api/fish", json={"tagg": "x", "sex": "fishy", "arrived_on": "yesterday"})
    assert r.status_code == 422
    body = r.json()
    fields = {e["field"] for e in body["errors"]}
    assert {"tag", "tagg", "sex", "arrived_on"} <= fields
    assert "tag: Field required" in body["detail"]
    r = http.post(server.url + "/api/fish", json={"tag": "   "})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "tag"


def test_unknown_ids_are_404(client, server):
    assert status_of(client.fish, 999999)[0] == 404
    assert status_of(client.update_fish, 999999, notes="x")[0] == 404
    assert status_of(client.add_body_size, 999999, 20.0)[0] == 404
    assert http.delete(server.url + "/api/fish/999999").status_code == 404
    assert http.get(server.url + "/api/fish/abc").status_code == 422


def test_update(client):
    f = client.register_fish(unique("upd"))
    g = client.update_fish(f["id"], notes="moved", holding_tank="H9")
    assert g["notes"] == "moved" and g["holding_tank"] == "H9" and g["tag"] == f["tag"]
    other = client.register_fish(unique("upd"))
    status, detail = status_of(client.update_fish, other["id"], tag=f["tag"])
    assert status == 409 and f["tag"] in detail
    assert client.fish(other["id"])["tag"] == other["tag"]
    assert status_of(client.update_fish, f["id"], sex="dragon")[0] == 422


def test_due_fish_oldest_arrival_first_and_not_once_queued(client):
    late = client.register_fish(unique("late"), arrived_on="2026-12-10")
    early = client.register_fish(unique("early"), arrived_on="2020-01-01")
    undated = client.register_fish(unique("undated"))
    due = [f["id"] for f in client.list_fish(due=True)]
    assert due.index(early["id"]) < due.index(late["id"]) < due.index(undated["id"])
    exp = client.create_experiment(unique("due-exp"), "fixed")
    t = client.queue_trial(exp["id"], fish_id=late["id"])
    due = [f["id"] for f in client.list_fish(due=True)]
    assert late["id"] not in due and early["id"] in due
    assert client.fish(late["id"])["trial_id"] == t["id"]
    assert client.fish(late["id"])["trial_status"] == "queued"


def test_delete_a_fish_without_trial_but_not_one_with_a_trial(client, server):
    f = client.register_fish(unique("del"))
    client.add_body_size(f["id"], 20.0)
    client.delete_fish(f["id"])
    assert status_of(client.fish, f["id"])[0] == 404
    g = client.register_fish(unique("keep"))
    exp = client.create_experiment(unique("del-exp"), "random")
    client.queue_trial(exp["id"], fish_id=g["id"])
    r = http.delete(server.url + f"/api/fish/{g['id']}")
    assert r.status_code == 409 and "trial" in r.json()["detail"]
    assert client.fish(g["id"])["tag"] == g["tag"]


def test_body_sizes(client, server):
    f = client.register_fish(unique("size"))
    assert client.body_sizes(f["id"]) == []
    a = client.add_body_size(f["id"], 5.0)
    b = client.add_body_size(f["id"], 80.0, notes="re-measured")
    assert a["standard_length_mm"] == 5.0 and b["notes"] == "re-measured"
    assert [s["id"] for s in client.body_sizes(f["id"])] == [a["id"], b["id"]]
    assert client.fish(f["id"])["standard_length_mm"] == 80.0  # the latest
    for bad in (4.9, 80.5, -1, "big"):
        r = http.post(server.url + f"/api/fish/{f['id']}/body-sizes", json={"standard_length_mm": bad})
        assert r.status_code == 422 and r.json()["errors"][0]["field"] == "standard_length_mm"
    r = http.post(server.url + f"/api/fish/{f['id']}/body-sizes", json={"length": 20})
    assert r.status_code == 422
    assert len(client.body_sizes(f["id"])) == 2
