"""Several tanks on one service: the control step of 4 simulated tanks running at once at 25 Hz, against
one tank alone, in the same run.

    .venv/bin/python benchmarks/bench_tanks.py [--seconds 20] [--tanks 4]

Starts a real `tankside serve` (simulated tanks, real time, SQLite in a temporary folder), adds tanks
t2..tN through POST /api/tanks, then

1. runs one trial on the default tank alone for ``--seconds``;
2. runs one trial on each of the N tanks at once for ``--seconds``;

and reads each tank's GET /api/health/steps?tank=NAME: the compute time of every control step (p50, p99,
max) and how much later than its 40 ms schedule each step started (p99, max). Targets: every tank's step
p99 < 5 ms and no step later than 40 ms (one period) with N tanks at once; the ratio of the p99 with N
tanks to the p99 alone shows what the other tanks cost.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_service(folder: Path) -> tuple[subprocess.Popen, str]:
    cfg = folder / "bench.toml"
    cfg.write_text("[protocol]\nacclimatisation_s = 2.0\nexperimenter_reaction_s = 0.5\n")
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("TANKSIDE_")}
    proc = subprocess.Popen([sys.executable, "-m", "server.cli", "serve", "--port", str(port), "--data",
                             str(folder / "data"), "--no-viewer", "--tank", "sim", "--sim-speed", "1",
                             "--config", str(cfg), "--log-level", "warning"],
                            cwd=folder, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    proc.kill()
    raise SystemExit("the service did not start")


def run_phase(c: httpx.Client, tanks: list[str], seconds: float, tag: str) -> dict[str, dict]:
    exp = c.post("/api/experiments", json={"name": f"bench-{tag}", "control_mode": "fixed",
                                           "trial_duration_s": 3600}).json()
    ids = []
    for i, name in enumerate(tanks):
        f = c.post("/api/fish", json={"tag": f"{tag}-{i}", "arrived_on": "2000-01-01"}).json()
        t = c.post(f"/api/experiments/{exp['id']}/trials", json={"fish_id": f["id"]}).json()
        ids.append(t["id"])
    for tid, name in zip(ids, tanks):
        r = c.post(f"/api/trials/{tid}/start", json={"tank": name})
        r.raise_for_status()
    time.sleep(seconds)
    for tid in ids:
        c.post(f"/api/trials/{tid}/stop")
    return {name: c.get("/api/health/steps", params={"tank": name}).json() for name in tanks}


def row(name: str, s: dict) -> str:
    return (f"  {name:<8} steps {s['n']:5d}  p50 {s['p50_ms']:6.3f} ms  p99 {s['p99_ms']:6.3f} ms  "
            f"max {s['max_ms']:7.3f} ms   late p99 {s['late_p99_ms']:6.3f} ms  late max {s['late_max_ms']:7.3f} ms")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="wall time of each phase")
    ap.add_argument("--tanks", type=int, default=4)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-tanks-") as d:
        proc, url = start_service(Path(d))
        try:
            with httpx.Client(base_url=url, timeout=60) as c:
                names = ["default"] + [f"t{i}" for i in range(2, args.tanks + 1)]
                for n in names[1:]:
                    c.post("/api/tanks", json={"name": n, "kind": "sim"}).raise_for_status()
                alone = run_phase(c, ["default"], args.seconds, "alone")
                together = run_phase(c, names, args.seconds, "together")
        finally:
            proc.terminate()
            proc.wait(30)
    print(f"control steps at 25 Hz (period 40 ms), {args.seconds:g} s per phase, {os.cpu_count()} cores")
    print("1. one tank alone")
    print(row("default", alone["default"]))
    print(f"2. {args.tanks} tanks at once")
    for n, s in together.items():
        print(row(n, s))
    worst_p99 = max(s["p99_ms"] for s in together.values())
    worst_late = max(s["late_max_ms"] for s in together.values())
    print(f"   worst step p99 {worst_p99:.3f} ms (target < 5 ms: {'met' if worst_p99 < 5 else 'MISSED'}); "
          f"latest step {worst_late:.3f} ms late (target < 40 ms: {'met' if worst_late < 40 else 'MISSED'})")
    print(f"   p99 with {args.tanks} tanks / alone (default tank): {together['default']['p99_ms'] / alone['default']['p99_ms']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
