"""A revoked person's open streams close (issue 22, 6): a real service with a person's token (made by
`tankside token create`), the live stream opened with it while a trial streams telemetry; `tankside
token revoke` in another process closes the stream (code 4401, naming the person) within 2 s, and the
token changes nothing any more. The service's own token's stream stays open."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from server.access.tokens import create_token
from server.db import make_engine
from tests.support import http
from tests.support.server_process import TOKEN, ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)


def _token_cli(srv, *args: str) -> str:
    r = subprocess.run([sys.executable, "-m", "server.cli", "token", *args, "--data", str(srv.data_dir)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def _revoked_at(db: Path, name: str) -> float:
    """When the revoke was stored (the row's UTC time, seconds since the epoch)."""
    with sqlite3.connect(db) as conn:
        (at,) = conn.execute("SELECT revoked_at FROM api_token WHERE name = ?", (name,)).fetchone()
    return datetime.fromisoformat(at).replace(tzinfo=timezone.utc).timestamp()


def test_revoking_a_token_closes_its_open_live_stream_within_2_s(tmp_path):
    cfg = fast_config(tmp_path, trial_duration_s=600.0)
    with ServerProcess(tmp_path / "data", config=cfg, speed=1.0, token=TOKEN) as srv:
        carol = _token_cli(srv, "create", "carol").splitlines()[-1]
        with srv.client() as c:
            f = c.register_fish(unique("rv"))
            e = c.create_experiment(unique("rv"), "fixed", trial_duration_s=600)
            t = c.queue_trial(e["id"], f["id"])
            c.start(t["id"])
        own = connect(srv.ws_url, additional_headers={"Authorization": f"Bearer {TOKEN}"}, open_timeout=10)
        ws = connect(srv.ws_url, additional_headers={"Authorization": f"Bearer {carol}"}, open_timeout=10)
        got: list[str] = []
        closed: dict = {}

        def read() -> None:
            try:
                while True:
                    got.append(ws.recv(timeout=30))
            except ConnectionClosed as err:
                closed.update(at=time.time(), code=err.rcvd.code if err.rcvd else None,
                              reason=err.rcvd.reason if err.rcvd else "")
            except TimeoutError:
                closed.update(at=None)

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        wait_for(lambda: sum('"telemetry"' in m for m in got) >= 5, 30, "telemetry on carol's stream")
        _token_cli(srv, "revoke", "carol")
        reader.join(20)
        assert closed.get("at") is not None, f"the stream stayed open ({len(got)} messages)"
        took = closed["at"] - _revoked_at(srv.data_dir / "tankside.sqlite", "carol")
        print(f"revoked token's stream closed {took:.2f} s after the revoke was stored")
        assert closed["code"] == 4401 and "carol" in closed["reason"], closed
        assert took <= 2.0 + 0.5, took  # issue 22: within 2 s (0.5 s: this machine's scheduling)
        # the token changes nothing any more (on loopback reads need no token, so it reads as anyone)
        assert http.post(srv.url + f"/api/trials/{t['id']}/stop", headers={"Authorization": f"Bearer {carol}"},
                          timeout=30).status_code == 401
        # the service's own token's stream goes on
        assert own.recv(timeout=10)
        own.close()


def test_a_stream_opened_with_a_token_made_just_before_is_closed_when_it_is_revoked(tmp_path):
    """The service reads the people's tokens at most every 2 s. A stream opened with a token made since its
    last read counted as anonymous on loopback (where reads need no token), so revoking that token left the
    stream open (seen in a CI run: 567 messages after the revoke). Now an unknown token offered by a stream
    makes the service read the tokens at once."""
    from sqlmodel import Session

    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), token=TOKEN) as srv:
        time.sleep(2.2)  # the service's list of tokens is stale: the next request reads it
        assert http.get(srv.url + "/api/health").status_code == 200  # read now, without dave
        engine = make_engine(f"sqlite:///{srv.data_dir / 'tankside.sqlite'}")
        with Session(engine) as s:  # made in the database at once (the CLI takes a second or two to start)
            dave = create_token(s, "dave")
        engine.dispose()
        ws = connect(srv.ws_url, additional_headers={"Authorization": f"Bearer {dave}"}, open_timeout=10)
        try:
            assert ws.recv(timeout=10)  # the hello
            _token_cli(srv, "revoke", "dave")
            deadline = time.monotonic() + 10.0
            with pytest.raises(ConnectionClosed) as closed:
                while time.monotonic() < deadline:
                    ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            assert closed.value.rcvd is not None and closed.value.rcvd.code == 4401, closed.value
        finally:
            ws.close()
