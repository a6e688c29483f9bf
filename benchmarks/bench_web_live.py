"""Does the live page keep up with a whole trial? Headless Chromium keeps the live page open while a real
`tankside serve` runs one simulated trial; the figures at the start of the trial are the baseline, the
figures at its end are compared with them.

    .venv/bin/python benchmarks/bench_web_live.py                 # a real-time 10-minute trial at 25 Hz
    .venv/bin/python benchmarks/bench_web_live.py --speed 20      # the same trial 20x faster (stress)

Printed per sample: JS heap after a forced garbage collection (CDP HeapProfiler.collectGarbage +
Performance.getMetrics), DOM nodes, telemetry messages received, samples kept in the score series,
the message backlog (the service's newest step minus the page's newest step, read back to back), and the
drawing cost per frame (mean and 95th percentile of the tank drawing, and the 95th percentile of the gap
between animation frames). At the end: the ratios end / start.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.support.server_process import ServerProcess, fast_config  # noqa: E402

# the full browser a lab's panel runs in where it is installed (apt install chromium), else the headless shell the
# tests use (scripts/setup --browser)
CHROMIUM = next((p for p in ("/usr/bin/chromium", "/usr/lib/chromium/chromium-headless-shell") if Path(p).exists()),
                "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic"]

# Installed in the page: the gaps between animation frames (ms), the long tasks.
RECORDER = """() => {
  const r = window.__bench = {gaps: [], last: performance.now(), longTasks: 0};
  const tick = (t) => { r.gaps.push(t - r.last); r.last = t; if (r.gaps.length > 600) r.gaps.shift(); requestAnimationFrame(tick); };
  requestAnimationFrame(tick);
  try { new PerformanceObserver((l) => { r.longTasks += l.getEntries().length; }).observe({entryTypes: ["longtask"]}); } catch (e) {}
}"""

PAGE_FIGURES = """() => {
  const l = window.tankside.live, f = window.tankside.frames, b = window.__bench;
  const ms = Array.from(f.ms.slice(0, Math.min(f.count, f.ms.length)));
  const gaps = b.gaps.slice();
  b.gaps.length = 0;
  return {telemetry: l.stats.telemetry, series: l.series.n, stride: l.series.stride, last_step: l.stats.lastStep,
          last_t: l.stats.lastT,
          frames: f.count, draw_ms: ms, gaps_ms: gaps, long_tasks: b.longTasks, max_handle_ms: l.stats.maxHandleMs};
}"""


def pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=1.0, help="simulation speed (1: real time)")
    ap.add_argument("--trial-s", type=float, default=600.0, help="trial duration (s of trial time)")
    ap.add_argument("--samples", type=int, default=8, help="samples over the trial")
    ap.add_argument("--data", type=Path, default=None, help="data folder (default: a temporary one)")
    args = ap.parse_args()
    if not Path(CHROMIUM).exists():
        print(f"skipped: Debian's Chromium is not installed at {CHROMIUM}")
        return 0
    from playwright.sync_api import sync_playwright
    import tempfile

    tmp = tempfile.TemporaryDirectory(prefix="bench-web-")
    folder = args.data or Path(tmp.name)
    cfg = fast_config(folder)
    srv = ServerProcess(folder / "data", config=cfg, speed=args.speed, tank="sim")
    srv.start()
    rows = []
    try:
        api = httpx.Client(base_url=srv.url, timeout=30)
        fish = api.post("/api/fish", json={"tag": "bench-1"}).json()
        exp = api.post("/api/experiments", json={"name": "bench", "control_mode": "fixed",
                                                 "trial_duration_s": args.trial_s}).json()
        trial = api.post(f"/api/experiments/{exp['id']}/trials", json={"fish_id": fish["id"]}).json()
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1366, "height": 900})
            cdp = page.context.new_cdp_session(page)
            cdp.send("Performance.enable")
            page.goto(srv.url + "/#/live")
            page.wait_for_function("() => window.tankside && window.tankside.live.connection === 'connected'")
            page.evaluate(RECORDER)
            api.post(f"/api/trials/{trial['id']}/start").raise_for_status()
            # wait for the trial clock
            deadline = time.monotonic() + 120 / max(args.speed, 1) + 60
            while time.monotonic() < deadline:
                last = api.get("/api/live").json().get("last") or {}
                if last.get("trial_time_s") is not None:
                    break
                time.sleep(0.2)
            wall_trial_s = args.trial_s / args.speed
            interval = wall_trial_s / args.samples
            t0 = time.monotonic()
            print(f"trial {trial['id']}: {args.trial_s:.0f} s at speed {args.speed:g} "
                  f"({wall_trial_s:.0f} s wall); sampling every {interval:.1f} s", flush=True)
            header = (f"{'wall s':>7} {'trial s':>8} {'heap MB':>8} {'nodes':>6} {'msgs':>7} {'series':>7} "
                      f"{'backlog':>8} {'lag ms':>7} {'draw ms':>8} {'draw p95':>9} {'gap p95':>8} {'long':>5}")
            print(header)
            for i in range(args.samples + 1):
                target = t0 + i * interval - (1.0 if i == args.samples else 0.0)  # last sample just before the end
                while time.monotonic() < target:
                    time.sleep(0.05)
                cdp.send("HeapProfiler.collectGarbage")
                metrics = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
                fig = page.evaluate(PAGE_FIGURES)
                live = api.get("/api/live").json()
                last = live.get("last") or {}
                if not live.get("running"):
                    print("(the trial ended before this sample)")
                    break
                backlog = (last.get("step") or 0) - (fig["last_step"] or 0)
                lag_wall_s = ((last.get("t_s") or 0.0) - (fig["last_t"] or 0.0)) / args.speed
                row = {
                    "wall_s": time.monotonic() - t0,
                    "trial_s": last.get("trial_time_s") or 0.0,
                    "heap_mb": metrics.get("JSHeapUsedSize", float("nan")) / 1e6,
                    "nodes": metrics.get("Nodes", float("nan")),
                    "msgs": fig["telemetry"],
                    "series": fig["series"],
                    "backlog": backlog,
                    "lag_ms": lag_wall_s * 1000,
                    "draw_mean": statistics.fmean(fig["draw_ms"]) if fig["draw_ms"] else float("nan"),
                    "draw_p95": pct(fig["draw_ms"], 0.95),
                    "gap_p95": pct(fig["gaps_ms"], 0.95),
                    "long": fig["long_tasks"],
                }
                rows.append(row)
                print(f"{row['wall_s']:7.1f} {row['trial_s']:8.1f} {row['heap_mb']:8.2f} {row['nodes']:6.0f} "
                      f"{row['msgs']:7d} {row['series']:7d} {row['backlog']:8d} {row['lag_ms']:7.0f} {row['draw_mean']:8.2f} "
                      f"{row['draw_p95']:9.2f} {row['gap_p95']:8.1f} {row['long']:5d}", flush=True)
            browser.close()
    finally:
        srv.stop()
        tmp.cleanup()
    if len(rows) < 3:
        print("too few samples to compare")
        return 1
    start, end = rows[1], rows[-1]  # rows[0] is at the trial clock's start: nothing drawn yet
    rate = (end["msgs"] - start["msgs"]) / max(1e-9, end["wall_s"] - start["wall_s"])
    print()
    print(f"telemetry received: {end['msgs']} messages, {rate:.1f} per wall second")
    print(f"JS heap: start {start['heap_mb']:.2f} MB, end {end['heap_mb']:.2f} MB, ratio {end['heap_mb'] / start['heap_mb']:.2f}")
    print(f"DOM nodes: start {start['nodes']:.0f}, end {end['nodes']:.0f}, ratio {end['nodes'] / start['nodes']:.2f}")
    print(f"backlog (service's newest step minus the page's): start {start['backlog']} steps, end {end['backlog']} steps, "
          f"max {max(r['backlog'] for r in rows)}; as wall time: start {start['lag_ms']:.0f} ms, end {end['lag_ms']:.0f} ms "
          f"(one message every {1000 / 25:.0f} ms)")
    print(f"score series kept: {end['series']} samples (bounded: halved past 40000)")
    print(f"tank drawing per frame: start {start['draw_mean']:.2f} ms (p95 {start['draw_p95']:.2f}), "
          f"end {end['draw_mean']:.2f} ms (p95 {end['draw_p95']:.2f}), ratio {end['draw_mean'] / start['draw_mean']:.2f}")
    print(f"animation frame gap p95: start {start['gap_p95']:.1f} ms, end {end['gap_p95']:.1f} ms, "
          f"ratio {end['gap_p95'] / start['gap_p95']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
