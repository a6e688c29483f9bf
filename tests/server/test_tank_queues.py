"""A queue per tank on one real service: trials queued to a tank (one trial or a batch), a tank's queue
(``GET /api/trials?status=queued&tank=NAME``: queued to it or to any tank), a start without a tank runs
the trial on the tank it is queued to, naming another tank is a 409 with the reason, and "never twice"
and the mode alternation stay across tanks."""

from __future__ import annotations

import pytest

from server.client import ClientError
from tests.support.server_process import ServerProcess, fast_config, unique

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tank-queues")
    cfg = fast_config(tmp, acclimatisation_s=1.0, trial_duration_s=6.0)
    with ServerProcess(tmp / "data", config=cfg, speed=20.0) as s:
        yield s


@pytest.fixture
def c(srv):
    with srv.client() as client:
        if "qa" not in {t["name"] for t in client.tanks()}:
            client.create_tank("qa", kind="sim")
        yield client


def err(fn, *a, **kw) -> tuple[int, str]:
    with pytest.raises(ClientError) as e:
        fn(*a, **kw)
    return e.value.status, e.value.detail


def fish(c, n: int) -> list[dict]:
    return [c.register_fish(unique("fish"), arrived_on="2000-01-01") for _ in range(n)]


def test_trials_queued_to_a_tank_start_there_and_another_tank_is_409(c):
    e = c.create_experiment(unique("exp"), "fixed", trial_duration_s=6.0)
    f1, f2, f3 = fish(c, 3)
    a, b = c.queue_batch(e["id"], fish_ids=[f1["id"], f2["id"]], tank="qa")
    anywhere = c.queue_trial(e["id"], f3["id"])
    assert (a["queued_tank"], b["queued_tank"], anywhere["queued_tank"]) == ("qa", "qa", None)
    assert c.trial(a["id"])["queued_tank"] == "qa"

    mine = [t["id"] for t in c.trials(status="queued", tank="qa") if t["experiment_id"] == e["id"]]
    assert mine == [a["id"], b["id"], anywhere["id"]]  # its own and those for any tank, in queue order
    default = [t["id"] for t in c.trials(status="queued", tank="default") if t["experiment_id"] == e["id"]]
    assert default == [anywhere["id"]]

    status, detail = err(c.start, a["id"], tank="default")
    assert status == 409 and "queued to tank qa" in detail and "\n" not in detail, detail
    assert c.trial(a["id"])["status"] == "queued"
    started = c.start(a["id"])  # no tank named: the one it is queued to
    assert started["tank"] == "qa" and started["status"] == "running"
    assert c.start(anywhere["id"])["tank"] == "default"  # queued to any tank: the default tank
    assert c.wait(a["id"], timeout_s=30)["status"] == "completed"
    assert c.start(b["id"], tank="qa")["tank"] == "qa"  # naming the tank it is queued to is fine
    for t in (b, anywhere):
        assert c.wait(t["id"], timeout_s=30)["status"] == "completed"
    ran = {t["id"] for t in c.trials(tank="qa") if t["experiment_id"] == e["id"]}
    assert ran == {a["id"], b["id"]}  # the trials that ran on it
    assert c.trial(a["id"])["run_parameters"]["tank"] == "qa"


def test_a_tank_that_does_not_exist_queues_nothing(c):
    e = c.create_experiment(unique("exp"), "fixed", trial_duration_s=6.0)
    (f,) = fish(c, 1)
    for call in (lambda: c.queue_trial(e["id"], f["id"], tank="nope"),
                 lambda: c.queue_batch(e["id"], fish_ids=[f["id"]], tank="nope")):
        status, detail = err(call)
        assert status == 404 and "'nope' not found" in detail and "qa" in detail, detail
    assert c.trials(experiment_id=e["id"]) == []
    assert f["id"] in {x["id"] for x in c.list_fish(due=True)}  # still due
    status, _ = err(c.post, f"/api/experiments/{e['id']}/trials", {"fish_id": f["id"], "tank": ""})
    assert status == 422


def test_never_twice_and_the_mode_alternation_hold_across_the_tanks_queues(c):
    e = c.create_experiment(unique("exp"), "fixed", trial_duration_s=6.0, first_mode="competent")
    fs = fish(c, 4)
    modes = [c.queue_trial(e["id"], f["id"], tank=tank)["mode"]
             for f, tank in zip(fs, ["qa", "default", "qa", None])]
    assert modes == ["competent", "fixed", "competent", "fixed"]  # one alternation for the experiment
    status, detail = err(c.queue_trial, e["id"], fs[0]["id"], tank="default")
    assert status == 409 and "each fish is tested once" in detail  # held by its trial on qa's queue
    other = c.create_experiment(unique("exp"), "fixed", trial_duration_s=6.0)
    status, _ = err(c.queue_batch, other["id"], fish_ids=[fs[1]["id"]], tank="qa")
    assert status == 409
    for t in c.trials(status="queued", experiment_id=e["id"]):
        c.abort(t["id"])
