"""Soak: a real `tankside serve` for an hour (default) of back-to-back simulated trials in real time
(25 Hz) with live clients connected and the REST API polled. Printed, not asserted: at the start and
at the end, the service's memory (its process and its trial workers), the control step's compute time
(p50/p99/max of one trial, from GET /api/health/steps) and the REST latency (p50/p99 of one window),
with their end/start ratios; the REST errors and the live messages over the whole run.

    .venv/bin/python benchmarks/soak_service.py [--minutes 60] [--clients 10] [--rate 19]

The clients (WebSocket readers, one that never reads, the REST poller) run in their own process, as
they would on other machines.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


# ------------------------------------------------------------------------------------------ clients
async def clients(base: str, ws_url: str, n: int, rate_hz: float, seconds: float, window_s: float) -> None:
    """n live readers, one stalled client, REST GETs at rate_hz; one JSON line per window on stdout."""
    import httpx
    from websockets.asyncio.client import connect

    stop = time.monotonic() + seconds
    ws_msgs = [0]
    latencies: list[float] = []
    errors = [0]

    async def reader() -> None:
        while time.monotonic() < stop:
            try:
                async with connect(ws_url, max_size=None) as ws:
                    while time.monotonic() < stop:
                        try:
                            await asyncio.wait_for(ws.recv(), timeout=max(0.05, stop - time.monotonic()))
                            ws_msgs[0] += 1
                        except asyncio.TimeoutError:
                            return
            except OSError:
                await asyncio.sleep(1.0)

    async def stalled() -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        host, port = ws_url.split("//")[1].split("/")[0].split(":")
        sock.connect((host, int(port)))
        sock.setblocking(False)
        async with connect(ws_url, sock=sock, max_queue=1):  # never calls recv()
            await asyncio.sleep(max(0.0, stop - time.monotonic()))

    async def poller() -> None:
        paths = ["/api/live", "/api/trials", "/api/fish", "/api/health"]
        async with httpx.AsyncClient(base_url=base, timeout=30.0) as http:
            k = 0
            t0 = time.monotonic()
            while time.monotonic() < stop:
                delay = t0 + k / rate_hz - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
                t = time.perf_counter()
                try:
                    r = await http.get(paths[k % len(paths)])
                    if r.status_code >= 400:
                        errors[0] += 1
                except httpx.HTTPError:
                    errors[0] += 1
                latencies.append(time.perf_counter() - t)
                k += 1

    async def report() -> None:
        start = time.monotonic()
        while time.monotonic() < stop:
            await asyncio.sleep(min(window_s, max(0.1, stop - time.monotonic())))
            lat = sorted(latencies)
            latencies.clear()
            n = len(lat)
            print(json.dumps({"t_s": round(time.monotonic() - start, 1), "rest_n": n,
                              "rest_p50_ms": round(1000 * lat[n // 2], 2) if n else None,
                              "rest_p99_ms": round(1000 * lat[min(n - 1, int(0.99 * n))], 2) if n else None,
                              "errors": errors[0], "ws_msgs": ws_msgs[0]}), flush=True)

    await asyncio.gather(stalled(), poller(), report(), *(reader() for _ in range(n)))


# ------------------------------------------------------------------------------------------- driver
def rss_mb(pid: int, children: bool = False) -> float:
    """Resident memory of the service process (with ``children``: plus its fork server and trial
    worker), MB."""
    import psutil

    try:
        p = psutil.Process(pid)
        procs = [p, *p.children(recursive=True)] if children else [p]
    except psutil.NoSuchProcess:
        return float("nan")
    total = 0
    for q in procs:
        try:
            total += q.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return total / 1e6


def _ratio(a, b) -> str:
    return f"{b / a:.2f}" if a and b else "n/a"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="length of the soak (default 60)")
    ap.add_argument("--clients", type=int, default=10, help="WebSocket clients reading the live stream")
    ap.add_argument("--rate", type=float, default=19.0, help="REST requests per second")
    ap.add_argument("--role", choices=("driver", "clients"), default="driver")
    ap.add_argument("--url")
    ap.add_argument("--seconds", type=float)
    ap.add_argument("--window", type=float, default=30.0)
    a = ap.parse_args()
    if a.role == "clients":
        asyncio.run(clients(a.url, a.url.replace("http", "ws", 1) + "/ws/live", a.clients, a.rate, a.seconds,
                            a.window))
        return

    from server.client import TanksideClient
    from tests.support.server_process import ServerProcess, fast_config

    total_s = 60.0 * a.minutes
    trial_s = max(20.0, min(300.0, total_s / 6))  # at least a handful of trials in the run
    window_s = max(10.0, min(60.0, total_s / 10))
    with tempfile.TemporaryDirectory(prefix="tankside-soak-") as tmp:
        tmp = Path(tmp)
        cfg = fast_config(tmp, acclimatisation_s=5.0, lid_prompt_after_s=10.0, box_prompt_after_s=10.0)
        with ServerProcess(tmp / "data", config=cfg, speed=1.0) as srv, TanksideClient(srv.url) as c:
            n_fish = int(total_s / trial_s) + 5
            for i in range(n_fish):
                c.register_fish(f"S-{i:03d}")
            e = c.create_experiment("soak", "fixed", trial_duration_s=trial_s)
            print(f"Tankside soak: {a.minutes:g} min of real-time trials ({trial_s:.0f} s each, 25 Hz), "
                  f"{a.clients} WebSocket clients + 1 stalled, REST polled at {a.rate:g}/s", flush=True)
            proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--role", "clients", "--url", srv.url,
                                     "--clients", str(a.clients), "--rate", str(a.rate), "--seconds", str(total_s),
                                     "--window", str(window_s)], stdout=subprocess.PIPE, text=True)
            t0 = time.monotonic()
            rss = [(0.0, rss_mb(srv.proc.pid))]
            rss_all = [rss_mb(srv.proc.pid, children=True)]
            steps = []
            while time.monotonic() - t0 < total_s - 5:
                t = c.queue_trial(e["id"])
                c.start(t["id"])
                deadline = time.monotonic() + trial_s * 3 + 120
                while c.trial(t["id"])["status"] == "running" and time.monotonic() < deadline:
                    time.sleep(2.0)
                    if time.monotonic() - t0 > total_s:
                        c.stop(t["id"])
                        break
                s = c.get("/api/health/steps")
                s["trial"] = t["id"]
                steps.append(s)
                rss.append((time.monotonic() - t0, rss_mb(srv.proc.pid)))
                rss_all.append(rss_mb(srv.proc.pid, children=True))
                print(f"  trial {t['id']:3d} at {rss[-1][0] / 60:5.1f} min: {s.get('n', 0):6d} steps, "
                      f"p50 {s.get('p50_ms', float('nan')):.3f} ms, p99 {s.get('p99_ms', float('nan')):.3f} ms, "
                      f"max {s.get('max_ms', float('nan')):.2f} ms; memory {rss[-1][1]:.0f} MB "
                      f"(with fork server and workers {rss_all[-1]:.0f} MB)", flush=True)
            windows = [json.loads(line) for line in proc.communicate(timeout=total_s + 120)[0].splitlines()
                       if line.startswith("{")]
    first, last = steps[0], steps[-1]
    w0 = next((w for w in windows if w["rest_n"]), {})
    w1 = next((w for w in reversed(windows) if w["rest_n"]), {})
    print("\n                         start        end     end/start")
    print(f"service memory (MB)  {rss[0][1]:9.0f}  {rss[-1][1]:9.0f}   {_ratio(rss[0][1], rss[-1][1])}"
          f"   (after the first trial: {rss[1][1]:.0f} MB, ratio {_ratio(rss[1][1], rss[-1][1])})")
    print(f"  with its children  {rss_all[0]:9.0f}  {rss_all[-1]:9.0f}   {_ratio(rss_all[0], rss_all[-1])}")
    for key in ("p50_ms", "p99_ms", "max_ms"):
        print(f"control step {key:<8}{first.get(key, float('nan')):9.3f}  {last.get(key, float('nan')):9.3f}   "
              f"{_ratio(first.get(key), last.get(key))}")
    for key in ("rest_p50_ms", "rest_p99_ms"):
        print(f"{key:<20}{w0.get(key) or float('nan'):9.2f}  {w1.get(key) or float('nan'):9.2f}   "
              f"{_ratio(w0.get(key), w1.get(key))}")
    total = windows[-1] if windows else {}
    print(f"\n{len(steps)} trials; REST errors {total.get('errors', 'n/a')}; live messages received "
          f"{total.get('ws_msgs', 'n/a')} ({a.clients} clients)")


if __name__ == "__main__":
    main()
