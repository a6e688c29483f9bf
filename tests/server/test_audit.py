"""Per-person tokens (`tankside token`) and the audit log through a real service: a token made while the
service runs counts within seconds, every accepted change is logged with its owner's name, a trial's
entries are on GET /api/trials/{id}/audit, a revoked token is refused and its entries keep the name."""

from __future__ import annotations

import subprocess
import sys


import pytest

from server.client import TanksideClient
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


def _token(data, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "server.cli", "token", *args, "--data", str(data)],
                          capture_output=True, text=True, timeout=60)


def test_named_tokens_and_the_audit_log(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), speed=100.0) as srv:
        # without any token on loopback: changes are open and logged as anonymous
        with srv.client() as c:
            f0 = c.register_fish("before-tokens")
        made = _token(srv.data_dir, "create", "alice")
        assert made.returncode == 0, made.stderr
        alice = made.stdout.strip()
        assert alice.startswith("tks_") and "shown once" in made.stderr
        bob_file = tmp_path / "bob.token"
        assert _token(srv.data_dir, "create", "bob", "--output", str(bob_file)).returncode == 0
        bob = bob_file.read_text().strip()
        assert (bob_file.stat().st_mode & 0o777) == 0o600
        again = _token(srv.data_dir, "create", "alice")
        assert again.returncode == 2 and "active token already" in again.stderr
        # once a person has a token, changes need one (within the 2 s the service caches the list)
        wait_for(lambda: http.post(srv.url + "/api/fish", json={"tag": "anon"}).status_code == 401, 10,
                 "tokens to count")
        with TanksideClient(srv.url, token=alice) as a, TanksideClient(srv.url, token=bob) as b:
            f = a.register_fish("audited", arrived_on="2026-11-01")
            e = a.create_experiment("audit", "fixed", trial_duration_s=20)
            t = b.queue_trial(e["id"], fish_id=f["id"])
            b.start(t["id"])
            a.note(t["id"], "fish calm")
            a.wait(t["id"], timeout_s=60)
            a.update_fish(f0["id"], notes="edited by alice")
            assert http.get(srv.url + "/api/fish").status_code == 200  # reads stay open on loopback

            def trial_entries():
                rows = a.get(f"/api/trials/{t['id']}/audit")
                return rows if len(rows) >= 3 else None

            rows = wait_for(trial_entries, 10, "the trial's audit entries")
            assert [(r["actor"], r["action"]) for r in rows] == [("bob", "queue"), ("bob", "start"), ("alice", "note")]
            assert all(r["resource"] == "trial" and r["resource_id"] == t["id"] and r["at"].endswith("Z") for r in rows)
            log = a.get("/api/audit")
            assert ("alice", "register", "fish", f["id"]) in {(r["actor"], r["action"], r["resource"], r["resource_id"]) for r in log}
            assert ("alice", "edit", "fish", f0["id"]) in {(r["actor"], r["action"], r["resource"], r["resource_id"]) for r in log}
            assert ("anonymous", "register", "fish", f0["id"]) in {(r["actor"], r["action"], r["resource"], r["resource_id"]) for r in log}
            assert not any(r["status"] >= 400 for r in log)  # refused requests change nothing and are not logged
        # revoked: refused within seconds; the entries keep the name
        assert _token(srv.data_dir, "revoke", "bob").returncode == 0
        wait_for(lambda: http.post(srv.url + "/api/fish", json={"tag": "by-bob"},
                                    headers={"Authorization": f"Bearer {bob}"}).status_code == 401, 10, "the revocation")
        listed = _token(srv.data_dir, "list")
        assert "alice\tcreated" in listed.stdout and "bob\tcreated" in listed.stdout and "revoked" in listed.stdout
        with TanksideClient(srv.url, token=alice) as a:
            assert [r["actor"] for r in a.get(f"/api/trials/{t['id']}/audit")][:2] == ["bob", "bob"]
        # a bad name is one line
        bad = _token(srv.data_dir, "create", "no spaces")
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
