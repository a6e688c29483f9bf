"""Memory under generated requests: a real `tankside serve`, a few fish, experiments and a finished trial,
then Schemathesis (every operation of the API document, generated valid and invalid requests, a fixed
seed). Printed, not asserted: the service's RSS (its own process, from /proc) after the start, after a
warm-up (every experiment's results, figures, archive and CSV fetched once; the baseline) and after the
generated requests, with the ratio after/baseline, and what the caches hold
(GET /api/health/memory). With --tracemalloc the service runs with TANKSIDE_TRACEMALLOC_DIR and the lines that
grew most between the baseline and the end are printed (server/memory_debug.py).

    .venv/bin/python benchmarks/soak_memory.py [--examples 100] [--seed 20261215] [--compare] [--tracemalloc]

--compare first runs the same soak with glibc's malloc defaults (TANKSIDE_MALLOC_DEFAULTS=1: the
service's arena limit and trims off, server/malloc_arenas.py), then as the service sets malloc, and
prints both with the growth per 1000 requests. Issue 22 measured 596 MB after about 17,000 requests; the
bound is 300 MB. With Schemathesis 4.32, --examples 100 makes about 6,400 requests and --examples 280
about 17,000 (docs/service.md "Memory").
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from server.malloc_arenas import OFF_VARIABLE  # noqa: E402
from tests.support.server_process import TOKEN, ServerProcess, fast_config  # noqa: E402


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class RssSampler(threading.Thread):
    """The service's RSS every ``every_s`` seconds while the generated requests run (MB over time)."""

    def __init__(self, pid: int, every_s: float = 15.0) -> None:
        super().__init__(daemon=True)
        self.pid, self.every_s, self.samples = pid, every_s, []
        self.stopped = threading.Event()

    def run(self) -> None:
        t0 = time.monotonic()
        while not self.stopped.wait(self.every_s):
            self.samples.append((time.monotonic() - t0, rss_mb(self.pid)))


def snapshot(pid: int, folder: Path, n: int) -> Path:
    os.kill(pid, signal.SIGUSR1)
    done = folder / f"snapshot-{n}.done"
    deadline = time.monotonic() + 300
    while not done.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    return folder / f"snapshot-{n}.tracemalloc"


def warm_up(c, experiments: list[int]) -> None:
    """The loops of issue 22's second figure: results, every figure, the archive and the CSV."""
    for exp_id in experiments:
        for path in (f"/api/experiments/{exp_id}/results", f"/api/experiments/{exp_id}/trials.csv",
                     f"/api/experiments/{exp_id}/archive"):
            c.http.get(path, timeout=600)
        for name in ("avoidance", "follow", "approaches", "episodes", "speeds", "carefulness"):
            for fmt in ("svg", "png"):
                c.http.get(f"/api/experiments/{exp_id}/figures/{name}.{fmt}", timeout=600)


def requests_made(out: str) -> int | None:
    """The number of generated requests Schemathesis reports ("3009 generated")."""
    import re

    found = re.findall(r"(\d[\d,]*) generated", out)
    return int(found[-1].replace(",", "")) if found else None


def soak(args, label: str, env: dict) -> dict:
    """One service, the warm-up and the generated requests; prints and returns the figures."""
    schemathesis = Path(sys.executable).parent / "schemathesis"
    with tempfile.TemporaryDirectory(prefix="tankside-soak-memory-") as tmp:
        tmp_path = Path(tmp)
        trace_dir = tmp_path / "tracemalloc"
        env = {**env, "TANKSIDE_TRACEMALLOC_DIR": str(trace_dir)} if args.tracemalloc else env
        with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), token=TOKEN, env=env,
                           extra_args=("--reads-need-token",)) as srv, srv.client() as c:
            pid = srv.proc.pid
            fish = [c.register_fish(f"mem-{i}", arrived_on="2026-11-01") for i in range(6)]
            exp = c.create_experiment("mem-experiment", "fixed", trial_duration_s=20)
            trials = c.queue_batch(exp["id"], fish_ids=[f["id"] for f in fish[:3]])
            c.start(trials[0]["id"])
            c.wait(trials[0]["id"], timeout_s=120)
            c.add_body_size(fish[0]["id"], 21.5)
            started = rss_mb(pid)
            warm_up(c, [exp["id"]])
            baseline = rss_mb(pid)
            before = snapshot(pid, trace_dir, 1) if args.tracemalloc else None
            cmd = [str(schemathesis), "--config-file", str(ROOT / "tests" / "support" / "schemathesis.toml"),
                   "run", f"{srv.url}/openapi.json", "--header", f"Authorization: Bearer {TOKEN}",
                   "--checks", "not_a_server_error", "--max-examples", str(args.examples), "--seed", str(args.seed),
                   "--workers", "1", "--request-timeout", "30", "--no-shrink"]
            c.http.get("/openapi.json", timeout=300)  # built once (under tracemalloc it takes longer than Schemathesis waits)
            sampler = RssSampler(pid)
            sampler.start()
            t0 = time.monotonic()
            r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path,
                               env={**os.environ, "NO_COLOR": "1", "SCHEMATHESIS_HOOKS": "tests.support.schemathesis_hooks",
                                    "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])})
            elapsed = time.monotonic() - t0
            sampler.stopped.set()
            out = r.stdout + r.stderr
            after = rss_mb(pid)
            n = requests_made(out)
            per_1000 = (after - baseline) / n * 1000 if n else float("nan")
            print(f"[{label}] schemathesis: {args.examples} examples per operation, seed {args.seed}, {elapsed:.0f} s, "
                  f"exit {r.returncode}; {n} requests generated")
            print(f"[{label}] service RSS: {started:.0f} MB after the start, {baseline:.0f} MB after the warm-up "
                  f"(baseline), {after:.0f} MB after the generated requests; ratio after/baseline "
                  f"{after / baseline:.2f}; {per_1000:+.1f} MB per 1000 requests")
            print(f"[{label}] RSS over the run (s: MB):", ", ".join(f"{t:.0f}: {m:.0f}" for t, m in sampler.samples))
            if r.returncode != 0:  # what Schemathesis found, to look at (the figures stand regardless)
                print(out[out.rfind("FAILURES"):][:3000] if "FAILURES" in out else out[-3000:])
            memory = c.http.get("/api/health/memory")
            if memory.status_code == 200:  # (a service without it: before the caches were bounded)
                print(f"[{label}] GET /api/health/memory:", json.dumps({k: v for k, v in memory.json().items() if k != "rss_mb"}))
            if args.tracemalloc:
                from server.memory_debug import top_growth

                end = snapshot(pid, trace_dir, 2)
                print("grew most between the baseline and the end (tracemalloc):")
                for line in top_growth(before, end):
                    print(line)
    return {"baseline": baseline, "after": after, "requests": n, "per_1000": per_1000}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=100, help="Schemathesis examples per operation and phase")
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--tracemalloc", action="store_true", help="print the allocation sites that grew most")
    ap.add_argument("--compare", action="store_true",
                    help="first the same run with glibc's malloc defaults (TANKSIDE_MALLOC_DEFAULTS=1), then as the service sets it")
    ap.add_argument("--glibc-defaults", action="store_true", help="only the run with glibc's malloc defaults")
    args = ap.parse_args()
    runs = [("glibc defaults", {OFF_VARIABLE: "1"})] if args.compare or args.glibc_defaults else []
    if not args.glibc_defaults:
        runs.append(("service", {}))
    done = {label: soak(args, label, env) for label, env in runs}
    if args.compare:
        old, new = done["glibc defaults"], done["service"]
        print(f"after the generated requests: {old['after']:.0f} MB with glibc's defaults, {new['after']:.0f} MB as "
              f"the service sets malloc (x{new['after'] / old['after']:.2f}); growth per 1000 requests "
              f"{old['per_1000']:+.1f} MB -> {new['per_1000']:+.1f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
