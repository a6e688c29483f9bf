"""An experiment's results through a real `tankside serve` process (simulated tank, high speed, 20-s trials):
a pre-trial gives the reference that experiment 1 then uses; the results route, every figure route, the
CSV and the archive (its tracks analyse again) answer; results change when one more trial ends; bad
input is a 4xx that says what to fix; a missing track is listed and left out."""

from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET
import zipfile

import pytest

from controller.analysis.figures import FIGURES
from controller.analysis.summary import summarise
from controller.config import load_config
from controller.tracks import read_track
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

SPEED = 400.0


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("results")
    with ServerProcess(d / "data", config=fast_config(d, trial_duration_s=20.0), speed=SPEED) as srv:
        yield srv


def _get(srv, path, status=200, **params):
    r = http.get(srv.url + path, params=params, timeout=60)
    assert r.status_code == status, (path, r.status_code, r.text[:300])
    return r


def _post(srv, path, body, status=201):
    r = http.post(srv.url + path, json=body, timeout=30)
    assert r.status_code == status, (path, r.status_code, r.text[:300])
    return r.json()


def _run_trial(srv, exp_id: int) -> dict:
    c = srv.client()
    t = c.queue_trial(exp_id)
    c.start(t["id"])
    return c.wait(t["id"], timeout_s=60, poll_s=0.1)


def _fish(srv, n: int, prefix: str) -> None:
    c = srv.client()
    for i in range(n):
        f = c.register_fish(f"{prefix}{i}")
        c.add_body_size(f["id"], 25.0 + 1.5 * i)


def _svg_ok(data: bytes) -> ET.Element:
    root = ET.fromstring(data)
    assert root.tag.endswith("svg") and len(data) > 2000
    return root


def _texts(root: ET.Element) -> str:
    return " ".join(t for e in root.iter() for t in (e.text or "",))


def test_pretrial_reference_results_figures_csv_archive(server, tmp_path):
    srv = server
    _fish(srv, 8, "R")
    pre = _post(srv, "/api/experiments", {"name": "pretrials", "kind": "pretrial", "trial_duration_s": 20})
    assert pre["kind"] == "pretrial" and pre["modes"] == ["competent"] and pre["control_mode"] is None
    # no finished pre-trial yet: an experiment cannot take its reference
    r = http.post(srv.url + "/api/experiments", json={"name": "e1", "control_mode": "fixed",
                                                      "reference_experiment_id": pre["id"]}, timeout=10)
    assert r.status_code == 409 and "no finished trial" in r.json()["detail"]
    empty = _get(srv, f"/api/experiments/{pre['id']}/results").json()
    assert empty["message"] == "no finished trial yet" and empty["reference_distribution"] is None
    svg = _get(srv, f"/api/experiments/{pre['id']}/figures/follow.svg").content
    assert "no finished trial yet" in _texts(_svg_ok(svg))

    first = _run_trial(srv, pre["id"])
    assert first["mode"] == "competent" and first["fixed_value"] is None
    pres = _get(srv, f"/api/experiments/{pre['id']}/results").json()
    ref, mean = pres["reference_distribution"], pres["reference_mean"]
    assert len(ref) == 10 and sum(ref) == pytest.approx(1.0, abs=1e-4) and 0 <= mean <= 1
    assert pres["N"] == {"competent": 1} and pres["comparison"] == {}

    e1 = _post(srv, "/api/experiments", {"name": "e1", "control_mode": "fixed", "trial_duration_s": 20,
                                         "reference_experiment_id": pre["id"]})
    trials = [_run_trial(srv, e1["id"]) for _ in range(4)]
    assert sorted(t["mode"] for t in trials) == ["competent", "competent", "fixed", "fixed"]
    for t in trials:  # the values the trials ran with are the pre-trial's
        assert t["fixed_value"] == pytest.approx(mean) and t["reference_distribution"] == pytest.approx(ref)

    res = _get(srv, f"/api/experiments/{e1['id']}/results").json()
    assert res["N"] == {"competent": 2, "fixed": 2} and len(res["trials"]) == 4
    assert res["experiment"]["reference_experiment_id"] == pre["id"]
    for r in res["trials"]:  # the worker ran the fixed trials with the pre-trial's mean, not the default 0.528
        if r["mode"] == "fixed":
            assert r["carefulness_mean"] == pytest.approx(mean, abs=1e-6)
    row = res["trials"][0]
    assert {"trial_id", "fish_tag", "body_size_mm", "mode", "status", "follow_mean_s", "approach_count"} <= set(row)
    c = res["comparison"]["follow_mean_s"]
    assert c["N1"] == 2 and c["N2"] == 2 and c["text"].startswith("competent: ") and "U=" in c["text"]
    assert res["body_size_t"]["df"] == 2 and res["body_size_t"]["text"].startswith("t_2 = ")
    assert res["pooled"]["trials"] == 4 and res["pooled"]["trial_time_s"] > 0
    json.dumps(res, allow_nan=False)

    for name in FIGURES:
        root = _svg_ok(_get(srv, res["links"]["figures"][name]).content)
        assert "N=" in _texts(root) or name == "episodes", name
    png = _get(srv, f"/api/experiments/{e1['id']}/figures/avoidance.png").content
    assert png.startswith(b"\x89PNG") and len(png) > 2000
    # include is a set, and a figure is rendered once per set of trials drawn: the same statuses in another
    # order, or one more status that no trial has (none was interrupted), render nothing new
    held = _get(srv, "/api/health/memory").json()["results_cache"]
    for include in ("stopped,completed", "completed,stopped,interrupted", "interrupted,stopped,completed,stopped"):
        again = _get(srv, f"/api/experiments/{e1['id']}/figures/follow.svg", include=include).content
        assert again == _get(srv, res["links"]["figures"]["follow"]).content
    now = _get(srv, "/api/health/memory").json()["results_cache"]
    assert now["figures"] == held["figures"], (held, now)
    assert now["results"] == held["results"] + 1, (held, now)  # completed,stopped,interrupted: its own results
    # nor does a trial aborted (never drawn) or a body size entered: the results change,
    # the figures are the ones already rendered
    aborted = srv.client().queue_trial(e1["id"])
    _post(srv, f"/api/trials/{aborted['id']}/abort", {}, status=200)
    _post(srv, f"/api/fish/{trials[0]['fish_id']}/body-sizes", {"standard_length_mm": 24.0})
    changed = _get(srv, f"/api/experiments/{e1['id']}/results").json()
    assert changed["body_size_t"] != res["body_size_t"]  # recomputed
    for name in FIGURES:
        _get(srv, res["links"]["figures"][name])
    assert _get(srv, "/api/health/memory").json()["results_cache"]["figures"] == now["figures"]

    text = _get(srv, f"/api/experiments/{e1['id']}/trials.csv").text
    rows = list(csv.reader(io.StringIO(text)))
    assert len(rows) == 5 and "follow_total_s [s]" in rows[0] and "body_size_mm [mm]" in rows[0]
    assert {r[0] for r in rows[1:]} == {str(t["id"]) for t in trials}

    z = zipfile.ZipFile(io.BytesIO(_get(srv, f"/api/experiments/{e1['id']}/archive").content))
    names = z.namelist()
    assert {"trials.csv", "results.json", "report.html"} <= set(names)
    tracks = [n for n in names if n.startswith("tracks/")]
    assert len(tracks) == 4
    cfg = load_config(fast_config(tmp_path, trial_duration_s=20.0))
    for n in tracks:
        z.extract(n, tmp_path)
        s = summarise(read_track(tmp_path / n), cfg)
        stored = next(r for r in res["trials"] if n.endswith(f"trial-{r['trial_id']:05d}-{r['mode']}.hdf5"))
        assert s["follow_total_s"] == stored["follow_total_s"] and s["approach_count"] == stored["approach_count"]
    assert json.loads(z.read("results.json"))["N"] == res["N"]

    # one more trial ends: the results follow
    _run_trial(srv, e1["id"])
    after = wait_for(lambda: (lambda r: r if len(r["trials"]) == 5 else None)(
        _get(srv, f"/api/experiments/{e1['id']}/results").json()), 10, "the fifth trial in the results")
    assert sum(after["N"].values()) == 5
    assert after["comparison"]["follow_mean_s"]["N1"] + after["comparison"]["follow_mean_s"]["N2"] == 5

    # a track missing on disk: that trial is listed with the reason, the rest still computed
    gone = srv.data_dir / "tracks" / f"trial-{trials[0]['id']:05d}-{trials[0]['mode']}.hdf5"
    gone.unlink()
    lost = _get(srv, f"/api/experiments/{e1['id']}/results").json()
    assert len(lost["trials"]) == 4
    assert any(x["trial_id"] == trials[0]["id"] and "missing" in x["reason"] for x in lost["left_out"])


def test_bad_input(server):
    srv = server
    assert "not found" in _get(srv, "/api/experiments/999/results", 404).json()["detail"]
    e = _post(srv, "/api/experiments", {"name": "bad-input", "control_mode": "random"})
    assert "aborted" in _get(srv, f"/api/experiments/{e['id']}/results", 422, include="completed,aborted").json()["detail"]
    assert "avoidance" in _get(srv, f"/api/experiments/{e['id']}/figures/nope.svg", 404).json()["detail"]
    _get(srv, f"/api/experiments/{e['id']}/figures/follow.gif", 404)
    _get(srv, "/api/experiments/999/trials.csv", 404)
    r = http.post(srv.url + "/api/experiments", json={"name": "x", "kind": "pretrial", "control_mode": "fixed"}, timeout=10)
    assert r.status_code == 422 and "competent mode only" in r.text
    r = http.post(srv.url + "/api/experiments", json={"name": "y", "control_mode": "fixed",
                                                       "reference_experiment_id": e["id"]}, timeout=10)
    assert r.status_code == 409 and "not a pretrial" in r.text
    r = http.post(srv.url + "/api/experiments", json={"name": "z"}, timeout=10)
    assert r.status_code == 422 and "control_mode" in r.text
    res = _get(srv, f"/api/experiments/{e['id']}/results").json()
    assert res["message"] == "no finished trial yet" and res["N"] == {"competent": 0, "random": 0}
    for name in FIGURES:
        assert "no finished trial yet" in _texts(_svg_ok(_get(srv, f"/api/experiments/{e['id']}/figures/{name}.svg").content))


def test_a_pretrial_always_queues_the_competent_mode():
    from server.scheduling import choose_mode

    assert choose_mode({"competent": 3}, "competent", "competent", None) == "competent"
    assert choose_mode({}, None, "competent", None) == "competent"
    assert choose_mode({"competent": 1}, "competent", "competent", "fixed") == "fixed"
