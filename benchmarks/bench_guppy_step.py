"""One sequencing of the guppy's step for both engines? The cost of the engine's step function
(controller/sim/engine/fish_kick.py ``_guppy_step``) run as plain Python against SimulatedGuppy.step.

Issue 21 (a): the order of the guppy's step (kick, escape, flight, coasting, which draw comes next) is
written in both engines. One way to write it once would be for the Python guppy to call the engine's step
function, uncompiled, over its GuppyParams (a tuple) and GuppyState (a list). This measures what that would
cost: the same fish (one fish with a robot circling near it, out of the box, 15 000 steps = a 10-minute
trial at 25 Hz), stepped by SimulatedGuppy.step and by ``_guppy_step`` as plain Python (numba's JIT
disabled in a child process, NUMBA_DISABLE_JIT=1), from the same state and draws, in the same run; it
checks the two end in the same state and prints microseconds per step, the ratio and the 10-minute trial's
fish time. Usage:  python benchmarks/bench_guppy_step.py [--steps 15000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

_CHILD = "--child"


def _fish_and_robot_path(steps: int):
    import numpy as np

    from controller.config import TanksideConfig
    from controller.sim.world import SimulatedWorld

    cfg = TanksideConfig()
    w = SimulatedWorld(cfg, np.random.default_rng(3), n_fish=1, with_robot=False, fish_in_box=False)
    f = w.fish[0]
    # the robot circles 12 cm around the tank's centre at 10 cm/s: escapes, bouts and kicks all happen
    dt = cfg.dt_s
    path = []
    for k in range(steps):
        a = 10.0 / 12.0 * k * dt
        path.append((12.0 * math.cos(a), 12.0 * math.sin(a), -10.0 * math.sin(a), 10.0 * math.cos(a),
                     a + 0.5 * math.pi))
    return w, f, path


def _run(engine: str, steps: int) -> dict:
    w, f, path = _fish_and_robot_path(steps)
    d = f.draws
    if engine == "class":
        step = f.step
        t = time.perf_counter()
        for rx, ry, rvx, rvy, rh in path:
            step(True, rx, ry, rvx, rvy, rh)
        elapsed = time.perf_counter() - t
        state = list(f.state())
        counts = {"escapes": f.escapes, "follow_bouts": f.follow_bouts}
    else:
        from controller.sim.engine.fish_kick import _guppy_step

        gp = tuple(float(v) for v in f.params())
        gs = list(f.state())
        rng, nbuf, ubuf, idx = d.rng, d.normals, d.uniforms, d.idx
        t = time.perf_counter()
        for rx, ry, rvx, rvy, rh in path:
            _guppy_step(gp, gs, rx, ry, rvx, rvy, rh, rng, nbuf, ubuf, idx, False, False, False)
        elapsed = time.perf_counter() - t
        state = gs
        counts = {}
    w.close()
    return {"s": elapsed, "state": state, "counts": counts}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=15000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(_CHILD, choices=["class", "engine"])
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(_run(args.child, args.steps)))
        return 0
    results = {}
    for engine in ("class", "engine"):
        env = dict(os.environ)
        if engine == "engine":
            env["NUMBA_DISABLE_JIT"] = "1"
        runs = []
        for _ in range(args.repeats):
            out = subprocess.run([sys.executable, __file__, _CHILD, engine, "--steps", str(args.steps)],
                                 capture_output=True, text=True, env=env, check=True)
            runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
        results[engine] = (min(r["s"] for r in runs), runs[0]["state"], runs[0]["counts"])
    n = args.steps
    same = results["class"][1] == results["engine"][1]
    print(f"the same end state in both: {same}   (the fish's escapes and following bouts: {results['class'][2]})")
    base = results["class"][0]
    for engine, label in (("class", "SimulatedGuppy.step"), ("engine", "_guppy_step, plain Python")):
        t = results[engine][0]
        print(f"{label:26s} {t / n * 1e6:7.2f} us/step   {n} steps {t * 1000:7.1f} ms   {t / base:5.2f} x the class")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
