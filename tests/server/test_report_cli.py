"""`tankside report` on two sets of simulated track files, and on a stored experiment (a real SQLite file
migrated by Alembic): it writes one self-contained report.html that opens in headless Chromium with the
network cut off (no request leaves the file), with the comparison table and every figure; a bad file is
one line naming it and exit 2."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from controller.analysis.figures import FIGURES
from controller.config import load_config
from controller.loop import run_unpaced, simulated_trial

pytestmark = [pytest.mark.integration, pytest.mark.browser]  # opens the report in headless Chromium



@pytest.fixture(scope="module")
def tracks(tmp_path_factory) -> dict[str, list[Path]]:
    d = tmp_path_factory.mktemp("report-tracks")
    cfg = load_config(None, {"protocol": {"trial_duration_s": 90.0}})
    out: dict[str, list[Path]] = {"competent": [], "fixed": []}
    for mode in out:
        for seed in range(3):
            p = d / f"{mode}-{seed}.hdf5"
            run_unpaced(simulated_trial(cfg, mode, seed, p))
            out[mode].append(p)
    return out


def _tankside(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "server.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


def _open_offline(page_path: Path) -> dict:
    from tests.support.panel_browser import chromium  # skips without Chromium or Playwright

    requests, errors = [], []
    with chromium() as b:
        ctx = b.new_context(offline=True)
        pg = ctx.new_page()
        pg.on("request", lambda r: requests.append(r.url))
        pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.goto(page_path.as_uri())
        found = pg.evaluate("""() => ({
            title: document.querySelector('h1').textContent,
            figures: [...document.querySelectorAll('figure')].map(f => ({id: f.id,
                svg: !!f.querySelector('svg'), w: f.querySelector('svg') ? f.querySelector('svg').getBoundingClientRect().width : 0})),
            rows: [...document.querySelectorAll('table')[0].querySelectorAll('tbody tr')].map(r => r.textContent),
        })""")
    found["requests"] = requests
    found["errors"] = errors
    return found


def test_report_of_two_sets_of_files_opens_offline(tracks, tmp_path):
    out = tmp_path / "rep"
    r = _tankside("report", *tracks["competent"], "--against", *tracks["fixed"], "--names", "competent,fixed",
                  "--out", out)
    assert r.returncode == 0, r.stderr
    page = out / "report.html"
    assert page.is_file() and "report:" in r.stdout
    for name in FIGURES:
        assert (out / f"{name}.svg").stat().st_size > 2000
    html = page.read_text()
    assert not re.search(r"""(src|href|url)\s*[=(]\s*["']?(https?:)?//""", html)  # nothing to fetch
    found = _open_offline(page)
    assert found["requests"] == [page.as_uri()], found["requests"]  # the file itself, nothing else
    assert not found["errors"], found["errors"]
    assert [f["id"] for f in found["figures"]] == [f"figure-{n}" for n in FIGURES]
    assert all(f["svg"] and f["w"] > 200 for f in found["figures"])
    assert any(row.startswith("mean follow episode (s)") and "N1/N2=3/3" in row for row in found["rows"])


def test_a_bad_file_is_one_line_and_exit_2(tracks, tmp_path):
    bad = tmp_path / "broken.hdf5"
    bad.write_bytes(b"not a track")
    r = _tankside("report", tracks["competent"][0], "--against", bad, "--out", tmp_path / "x")
    assert r.returncode == 2 and "broken.hdf5" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    r = _tankside("report", tracks["competent"][0], "--out", tmp_path / "x")
    assert r.returncode == 2 and "--against" in r.stderr
    r = _tankside("report", "--experiment", "1", "--data", tmp_path / "nothing", "--out", tmp_path / "x")
    assert r.returncode == 2 and "no database" in r.stderr


def test_report_of_a_stored_experiment(tracks, tmp_path):
    from sqlmodel import Session

    from server import db
    from server.models import BodySize, Experiment, Fish, Trial, utcnow

    data = tmp_path / "data"
    (data / "tracks").mkdir(parents=True)
    url = f"sqlite:///{data / 'tankside.sqlite'}"
    db.upgrade(url)
    engine = db.make_engine(url)
    with Session(engine) as s:
        exp = Experiment(name="stored", control_mode="fixed")
        s.add(exp)
        s.commit()
        s.refresh(exp)
        n = 0
        for mode, files in tracks.items():
            for p in files:
                n += 1
                f = Fish(tag=f"S{n}")
                s.add(f)
                s.commit()
                s.refresh(f)
                s.add(BodySize(fish_id=f.id, standard_length_mm=26.0 + n))
                rel = f"tracks/{p.name}"
                shutil.copy(p, data / rel)
                s.add(Trial(experiment_id=exp.id, fish_id=f.id, mode=mode, status="completed", seed=n, track_file=rel))
        # aborted after it had started (one taken off the queue before it started is not listed at all)
        s.add(Trial(experiment_id=exp.id, fish_id=f.id, mode="fixed", status="aborted", seed=99, started_at=utcnow()))
        s.commit()
        exp_id = exp.id
    engine.dispose()
    r = _tankside("report", "--experiment", exp_id, "--data", data, "--out", tmp_path / "stored", "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["N"] == {"competent": 3, "fixed": 3}
    assert res["body_size_t"]["df"] == 4 and res["left_out"][0]["status"] == "aborted"
    assert "follow_mean_s" in res["comparison"] and (tmp_path / "stored" / "report.html").is_file()
    r = _tankside("report", "--experiment", 42, "--data", data, "--out", tmp_path / "none")
    assert r.returncode == 2 and "experiment 42 not found" in r.stderr
