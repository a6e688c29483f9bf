"""A small headless client of the Tankside service (httpx for REST, websockets for the live stream).

    from server.client import TanksideClient
    with TanksideClient("http://127.0.0.1:8000") as c:
        fish = c.register_fish("F-001", arrived_on="2026-12-01")
        exp = c.create_experiment("exp1", control_mode="fixed")
        trials = c.queue_batch(exp["id"], count=4)
        c.start(trials[0]["id"])
        done = c.wait(trials[0]["id"])
        c.add_body_size(fish["id"], 21.5)
        c.download_track(done["id"], "trial-1.hdf5")

Every error of the service raises :class:`ClientError` with its status and the service's message.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import httpx

from controller.statuses import FINISHED_STATUSES

ENDED = FINISHED_STATUSES


class ClientError(Exception):
    def __init__(self, status: int, detail: str) -> None:
        super().__init__(f"{status}: {detail}")
        self.status = status
        self.detail = detail


class TanksideClient:
    def __init__(self, base_url: str = "http://127.0.0.1:8000", *, token: str | None = None,
                 timeout_s: float = 30.0) -> None:
        self.base_url = base_url.rstrip("/")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.Client(base_url=self.base_url, headers=headers, timeout=timeout_s)

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> "TanksideClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- plumbing ------------------------------------------------------------------------------------
    def request(self, method: str, path: str, **kw):
        try:
            r = self.http.request(method, path, **kw)
        except httpx.HTTPError as err:
            raise ClientError(0, f"cannot reach the service at {self.base_url}: {err}") from None
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail", r.text)
            except ValueError:
                detail = r.text
            raise ClientError(r.status_code, detail if isinstance(detail, str) else json.dumps(detail))
        if r.status_code == 204 or not r.content:
            return None
        return r.json()

    def get(self, path: str, **params):
        return self.request("GET", path, params={k: v for k, v in params.items() if v is not None})

    def post(self, path: str, body: dict | None = None):
        return self.request("POST", path, json=body if body is not None else {})

    # -- service ----------------------------------------------------------------------------------------
    def health(self) -> dict:
        return self.get("/api/health")

    def live(self) -> dict:
        return self.get("/api/live")

    # -- fish ---------------------------------------------------------------------------------------------
    def register_fish(self, tag: str, **fields) -> dict:
        return self.post("/api/fish", {"tag": tag, **fields})

    def list_fish(self, *, due: bool | None = None) -> list[dict]:
        return self.get("/api/fish", due=None if due is None else str(due).lower())

    def fish(self, fish_id: int) -> dict:
        return self.get(f"/api/fish/{fish_id}")

    def update_fish(self, fish_id: int, **fields) -> dict:
        return self.request("PATCH", f"/api/fish/{fish_id}", json=fields)

    def delete_fish(self, fish_id: int) -> None:
        self.request("DELETE", f"/api/fish/{fish_id}")

    def add_body_size(self, fish_id: int, standard_length_mm: float, notes: str | None = None) -> dict:
        body = {"standard_length_mm": standard_length_mm}
        if notes:
            body["notes"] = notes
        return self.post(f"/api/fish/{fish_id}/body-sizes", body)

    def body_sizes(self, fish_id: int) -> list[dict]:
        return self.get(f"/api/fish/{fish_id}/body-sizes")

    # -- experiments ----------------------------------------------------------------------------------------
    def create_experiment(self, name: str, control_mode: str, **fields) -> dict:
        return self.post("/api/experiments", {"name": name, "control_mode": control_mode, **fields})

    def experiments(self) -> list[dict]:
        return self.get("/api/experiments")

    def experiment(self, experiment_id: int) -> dict:
        return self.get(f"/api/experiments/{experiment_id}")

    def queue_trial(self, experiment_id: int, fish_id: int | None = None, *, tank: str | None = None) -> dict:
        """Queue one trial (to ``tank``'s queue; None: any tank)."""
        body = {"fish_id": fish_id} if fish_id is not None else {}
        return self.post(f"/api/experiments/{experiment_id}/trials", {**body, **({"tank": tank} if tank else {})})

    def queue_batch(self, experiment_id: int, *, count: int | None = None,
                    fish_ids: list[int] | None = None, tank: str | None = None) -> list[dict]:
        body = {"count": count} if fish_ids is None else {"fish_ids": fish_ids}
        if tank:
            body["tank"] = tank
        return self.post(f"/api/experiments/{experiment_id}/trials/batch", body)

    # -- trials ----------------------------------------------------------------------------------------------
    def trials(self, *, status: str | None = None, experiment_id: int | None = None,
               tank: str | None = None) -> list[dict]:
        """Trials in queue order; ``tank``: that tank's (queued to it or to any tank, or run on it)."""
        return self.get("/api/trials", status=status, experiment_id=experiment_id, tank=tank)

    def trial(self, trial_id: int) -> dict:
        return self.get(f"/api/trials/{trial_id}")

    def start(self, trial_id: int, tank: str | None = None) -> dict:
        """Start a queued trial, on ``tank`` (default: the tank it is queued to, else the default tank)."""
        return self.post(f"/api/trials/{trial_id}/start", {"tank": tank} if tank else None)

    # -- tanks --------------------------------------------------------------------------------------------
    def tanks(self) -> list[dict]:
        return self.get("/api/tanks")

    def create_tank(self, name: str, **fields) -> dict:
        return self.post("/api/tanks", {"name": name, **fields})

    def estop(self, tank: str = "default") -> dict:
        """Emergency stop: the robot holds at once, the running trial ends as stopped."""
        return self.post(f"/api/tanks/{tank}/estop")

    def stop(self, trial_id: int) -> dict:
        return self.post(f"/api/trials/{trial_id}/stop")

    def abort(self, trial_id: int) -> dict:
        return self.post(f"/api/trials/{trial_id}/abort")

    def acknowledge(self, trial_id: int, kind: str, text: str | None = None) -> dict:
        """kind: door_opened, lid_removed or box_removed (a pending prompt of the running trial)."""
        return self.post(f"/api/trials/{trial_id}/events", {"type": kind, **({"text": text} if text else {})})

    def note(self, trial_id: int, text: str) -> dict:
        return self.post(f"/api/trials/{trial_id}/events", {"type": "note", "text": text})

    def wait(self, trial_id: int, *, timeout_s: float = 3600.0, poll_s: float = 0.25) -> dict:
        """Poll until the trial has ended; returns it (raises TimeoutError)."""
        deadline = time.monotonic() + timeout_s
        while True:
            t = self.trial(trial_id)
            if t["status"] in ENDED:
                return t
            if time.monotonic() > deadline:
                raise TimeoutError(f"trial {trial_id} is still {t['status']} after {timeout_s:.0f} s")
            time.sleep(poll_s)

    def results(self, trial_id: int) -> dict | None:
        """The trial's summary (docs/method.md §8), None until it has ended (or when aborted)."""
        return self.trial(trial_id)["summary"]

    def trace(self, trial_id: int) -> dict:
        return self.get(f"/api/trials/{trial_id}/trace")

    def download_track(self, trial_id: int, path: str | Path) -> Path:
        path = Path(path)
        with self.http.stream("GET", f"/api/trials/{trial_id}/track") as r:
            if r.status_code >= 400:
                r.read()
                try:
                    detail = r.json().get("detail", r.text)
                except ValueError:
                    detail = r.text
                raise ClientError(r.status_code, detail)
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("wb") as fh:
                for chunk in r.iter_bytes():
                    fh.write(chunk)
        return path

    # -- live stream -------------------------------------------------------------------------------------------
    @property
    def ws_url(self) -> str:
        return "ws" + self.base_url.removeprefix("http") + "/ws/live"

    def stream(self, *, max_messages: int | None = None, timeout_s: float | None = None) -> Iterator[dict]:
        """The live messages (hello first), until ``max_messages`` or ``timeout_s`` (then it just ends)."""
        from websockets.sync.client import connect

        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        n = 0
        auth = self.http.headers.get("authorization")  # beyond loopback the live stream needs the token too
        with connect(self.ws_url, open_timeout=10, max_size=None,
                     additional_headers={"Authorization": auth} if auth else None) as ws:
            while max_messages is None or n < max_messages:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return
                try:
                    text = ws.recv(timeout=left)
                except TimeoutError:
                    return
                n += 1
                yield json.loads(text)
