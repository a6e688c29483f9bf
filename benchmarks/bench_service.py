"""The service under load: a real `tankside serve` process, simulated trials in real
time (25 Hz). Printed, not asserted:

1. control step time (compute time of one step, from the service's PacedRunner) with no clients, and
   with 50 WebSocket clients reading the 25 Hz stream while one more never reads; p99 ratio of the two
   (target: less than +10 %);
2. REST reads (GET trial, live state, fish list) at 100 requests/s during a running trial: p50/p99
   (target: p99 under 20 ms), with the step time during that phase.

    .venv/bin/python benchmarks/bench_service.py [--seconds 30] [--clients 50]

The clients run in their own processes, as they would on other machines.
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


# ---------------------------------------------------------------------------------------------- roles
async def ws_clients(url: str, n: int, seconds: float) -> dict:
    """n clients reading everything, plus one that connects and never reads."""
    from websockets.asyncio.client import connect

    counts = [0] * n
    stop = time.monotonic() + seconds

    async def reader(i: int) -> None:
        async with connect(url, max_size=None) as ws:
            while time.monotonic() < stop:
                try:
                    await asyncio.wait_for(ws.recv(), timeout=max(0.01, stop - time.monotonic()))
                    counts[i] += 1
                except asyncio.TimeoutError:
                    break

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    host, port = url.split("//")[1].split("/")[0].split(":")
    sock.connect((host, int(port)))
    sock.setblocking(False)
    async with connect(url, sock=sock, max_queue=1):  # the stalled client: never calls recv()
        print("ready", flush=True)
        await asyncio.gather(*(reader(i) for i in range(n)))
    return {"clients": n, "messages_min": min(counts), "messages_max": max(counts)}


async def rest_reads(base: str, rate_hz: float, seconds: float, trial_id: int) -> dict:
    """Open-loop GETs at rate_hz: each request is sent on schedule, whether the last has answered or not."""
    import httpx

    paths = [f"/api/trials/{trial_id}", "/api/live", "/api/fish"]
    latencies: list[float] = []
    async with httpx.AsyncClient(base_url=base, timeout=30.0,
                                 limits=httpx.Limits(max_connections=64, max_keepalive_connections=64)) as client:

        async def one(path: str) -> None:
            t0 = time.perf_counter()
            r = await client.get(path)
            latencies.append(time.perf_counter() - t0)
            r.raise_for_status()

        tasks = []
        t_start = time.perf_counter()
        k = 0
        while time.perf_counter() - t_start < seconds:
            delay = t_start + k / rate_hz - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            tasks.append(asyncio.create_task(one(paths[k % len(paths)])))
            k += 1
        await asyncio.gather(*tasks)
    lat = sorted(latencies)
    n = len(lat)
    return {"n": n, "rate_hz": round(n / seconds, 1), "p50_ms": round(1000 * lat[n // 2], 2),
            "p99_ms": round(1000 * lat[min(n - 1, int(0.99 * n))], 2), "max_ms": round(1000 * lat[-1], 2)}


# ---------------------------------------------------------------------------------------------- driver
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each phase (wall time)")
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--rate", type=float, default=100.0, help="REST requests per second")
    ap.add_argument("--role", choices=("driver", "ws", "rest"), default="driver")
    ap.add_argument("--url")
    ap.add_argument("--trial", type=int)
    a = ap.parse_args()
    if a.role == "ws":
        print(json.dumps(asyncio.run(ws_clients(a.url, a.clients, a.seconds))), flush=True)
        return
    if a.role == "rest":
        print(json.dumps(asyncio.run(rest_reads(a.url, a.rate, a.seconds, a.trial))), flush=True)
        return

    from server.client import TanksideClient
    from tests.support.server_process import ServerProcess, fast_config

    with tempfile.TemporaryDirectory(prefix="tankside-bench-") as tmp:
        tmp = Path(tmp)
        cfg = fast_config(tmp, acclimatisation_s=5.0)
        with ServerProcess(tmp / "data", config=cfg, speed=1.0) as srv, TanksideClient(srv.url) as c:
            for i in range(4):
                c.register_fish(f"B-{i}")
            e = c.create_experiment("bench", "fixed", trial_duration_s=600)
            trials = c.queue_batch(e["id"], count=3)
            me = [sys.executable, os.path.abspath(__file__)]

            def phase(trial: dict, label: str, helper: list[str] | None) -> tuple[dict, dict | None]:
                proc = None
                if helper is not None:
                    proc = subprocess.Popen(me + helper, stdout=subprocess.PIPE, text=True)
                    if "ws" in helper:
                        assert proc.stdout.readline().strip() == "ready"
                c.start(trial["id"])
                time.sleep(a.seconds)
                steps = c.get("/api/health/steps")
                c.abort(trial["id"])
                out = None
                if proc is not None:
                    out = json.loads(proc.communicate(timeout=a.seconds + 60)[0].strip().splitlines()[-1])
                print(f"{label:<44} steps {steps['n']:5d}  mean {steps['mean_ms']:.3f} ms  "
                      f"p50 {steps['p50_ms']:.3f} ms  p99 {steps['p99_ms']:.3f} ms  max {steps['max_ms']:.2f} ms"
                      f"  (period {steps['period_ms']:.0f} ms)")
                return steps, out

            print(f"Tankside service benchmark: real-time trials (25 Hz), {a.seconds:.0f} s per phase")
            base, _ = phase(trials[0], "1. no clients", None)
            loaded, ws = phase(trials[1], f"2. {a.clients} WebSocket clients + 1 stalled",
                               ["--role", "ws", "--url", srv.ws_url, "--clients", str(a.clients),
                                "--seconds", str(a.seconds + 2)])
            print(f"   clients received {ws['messages_min']}..{ws['messages_max']} messages each "
                  f"({ws['messages_min'] / a.seconds:.1f}..{ws['messages_max'] / a.seconds:.1f} per s)")
            ratio = loaded["p99_ms"] / base["p99_ms"]
            print(f"   control step p99 with clients / without: {ratio:.3f}  "
                  f"({100 * (ratio - 1):+.1f} %; target < +10 %)")
            rest_s = min(a.seconds, 10.0)
            c.start(trials[2]["id"])
            time.sleep(1.0)
            r = subprocess.run(me + ["--role", "rest", "--url", srv.url, "--rate", str(a.rate),
                                     "--seconds", str(rest_s), "--trial", str(trials[2]["id"])],
                               capture_output=True, text=True, timeout=rest_s + 60)
            rest = json.loads(r.stdout.strip().splitlines()[-1])
            steps = c.get("/api/health/steps")
            c.abort(trials[2]["id"])
            print(f"3. REST reads at {rest['rate_hz']:.0f}/s during a trial   n {rest['n']}  p50 {rest['p50_ms']:.2f} ms  "
                  f"p99 {rest['p99_ms']:.2f} ms  max {rest['max_ms']:.2f} ms  (target p99 < 20 ms)")
            print(f"   control step during the reads: p99 {steps['p99_ms']:.3f} ms "
                  f"(ratio to no clients {steps['p99_ms'] / base['p99_ms']:.3f})")


if __name__ == "__main__":
    main()
