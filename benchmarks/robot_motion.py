"""How the simulated robot moves in its approach and lead phases, and how its approaches are counted.

Three parts (docs/guppy-model-fits.md, "The robot side and the measurement", quotes them):

- **approach phases by carefulness** (simulated experiment-1 trials, competent and fixed alternating, the
  compiled engine, the trial proper; the approach cut by the trial's end left out): per bin of the phase's
  mean carefulness, the number of phases and the medians of their duration, the fish-robot distance at the
  start and at the hand-over, the robot's mean speed and its share of the cap (docs/method.md §5), the share
  of the phase's steps with the robot standing (< 0.5 cm/s), and the fish's mean speed and share of still
  steps (< 1 cm/s);
- **leads and the count of approaches**: the leads per trial, their median length, the share shorter than
  2, 3 and 5 s, and the approaches per trial and their mean duration (analysis/summary.py's measure) when
  approach phases separated by a lead shorter than 0 (as counted), 2, 3 or 5 s are taken as one;
- **the robot alone in a lead** (docs/method.md §6, §7): the robot on the lead's bursts for 60 s with the
  fish always within the waiting distance, from (-40, 0) heading +y: the bursts it drives, its speed
  percentiles and its share of steps below 1 cm/s (the lead's own pace, without a fish to wait for).

    python benchmarks/robot_motion.py [--trials 40] [--seed 2500000] [--set SECTION.KEY=JSON ...]

Speeds in cm/s from positions per control step (|p_t - p_{t-1}| / dt), distances in cm, times in s.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.analysis.episodes import runs  # noqa: E402
from controller.config import load_config  # noqa: E402

BINS = (0.0, 0.3, 0.6, 0.8, 0.9, 1.0)  # carefulness bins: [0, .3], (.3, .6], ... (.9, 1]
STAND_CM_S = 0.5
STILL_FISH_CM_S = 1.0
JOIN_GAPS_S = (0.0, 2.0, 3.0, 5.0)


def step_speeds(xy: np.ndarray, dt_s: float) -> np.ndarray:
    """|p_t - p_{t-1}| / dt per step, NaN at the first."""
    xy = np.asarray(xy, dtype=float)
    return np.r_[np.nan, np.hypot(*np.diff(xy, axis=0).T) / dt_s]


def joined(phases: list[tuple[int, int]], gap_steps: float) -> list[tuple[int, int, int]]:
    """(start, end, steps inside a phase) of the approach phases ``phases`` (sorted (start, end) runs) with
    those separated by fewer than ``gap_steps`` steps (a short lead) taken as one; the steps between them
    are not counted as approach. ``gap_steps`` 0: the phases as they are."""
    out: list[tuple[int, int, int]] = []
    for s, e in phases:
        if out and s - out[-1][1] < gap_steps:
            a, _, n = out[-1]
            out[-1] = (a, e, n + (e - s))
        else:
            out.append((s, e, e - s))
    return out


def approach_rows(phase: np.ndarray, carefulness: np.ndarray, fish_xy: np.ndarray, robot_xy: np.ndarray,
                  dt_s: float, cfg) -> list[dict]:
    """One dict per approach phase of a trial proper (``phase`` codes, docs/method.md §5-§6), the last one
    left out when the trial ends in it: mean carefulness ``a``, duration ``dur``, distance at the start ``d0``
    and at its last step ``d1``, robot speed ``robot`` and its ratio to the cap ``of_cap``, the share of
    standing steps ``stand``, fish speed ``fish`` and the share of still fish steps ``fish_still``."""
    from controller.behaviour.approach import approach_speed_cap_cm_s
    from controller.trial_log import Phase

    ap = cfg.approach
    rs = step_speeds(robot_xy, dt_s)
    fs = step_speeds(fish_xy, dt_s)
    d = np.hypot(*(np.asarray(fish_xy, float) - np.asarray(robot_xy, float)).T)
    rows = []
    for s, e in runs(np.asarray(phase) == Phase.APPROACH):
        if e == len(phase):
            continue
        a = float(np.mean(carefulness[s:e]))
        cap = float(np.mean([approach_speed_cap_cm_s(x, ap.v_max_cm_s, ap.speed_base, ap.speed_normaliser)
                             for x in carefulness[s:e]]))
        robot = float(np.nanmean(rs[s:e]))
        rows.append({"a": a, "dur": (e - s) * dt_s, "d0": float(d[s]), "d1": float(d[e - 1]), "robot": robot,
                     "of_cap": robot / cap, "stand": float(np.nanmean(rs[s:e] < STAND_CM_S)),
                     "fish": float(np.nanmean(fs[s:e])), "fish_still": float(np.nanmean(fs[s:e] < STILL_FISH_CM_S))})
    return rows


def count_rows(phase: np.ndarray, dt_s: float) -> dict:
    """The trial's leads (lengths in s) and, for each gap of JOIN_GAPS_S, (approaches, mean approach
    duration s) with the approach phases separated by a shorter lead taken as one."""
    from controller.trial_log import Phase

    phase = np.asarray(phase)
    approaches = runs(phase == Phase.APPROACH)
    out = {"leads": [(e - s) * dt_s for s, e in runs(phase == Phase.LEAD)]}
    for gap in JOIN_GAPS_S:
        j = joined(approaches, gap / dt_s)
        out[gap] = (len(j), sum(n for *_, n in j) * dt_s / len(j)) if j else (0, math.nan)
    return out


def lead_alone(cfg, seconds: float = 60.0) -> dict:
    """The robot alone on the lead's bursts (docs/method.md §6) for ``seconds``, the fish always within the
    waiting distance, from (-40, 0) heading +y: bursts driven, corners reached, speeds (percentiles, share
    below 1 cm/s) and the seconds per burst."""
    from controller.behaviour.lead import LeadState, lead_speed_cap_cm_s
    from controller.geometry import Tank
    from controller.robot.simulated import SimulatedRobot

    tank = Tank.from_config(cfg.tank)
    robot = SimulatedRobot(cfg, tank, -40.0, 0.0, math.pi / 2)
    ld = cfg.lead
    limits = (tank.half_width_cm - cfg.robot.target_margin_cm, tank.half_height_cm - cfg.robot.target_margin_cm)
    lead = LeadState(tank.corner_targets(ld.corner_inset_cm), ld.burst_cm, ld.wait_within_cm, ld.burst_done_cm,
                     limits)
    lead.begin(robot.x_cm, robot.y_cm)
    cap = lead_speed_cap_cm_s(cfg.approach.v_max_cm_s, ld.speed_factor, cfg.approach.speed_normaliser)
    near = 0.5 * ld.wait_within_cm
    xy = [(robot.x_cm, robot.y_cm)]
    for _ in range(int(round(seconds / cfg.dt_s))):
        robot.send(lead.target(robot.x_cm, robot.y_cm, near), cap)
        robot.step()
        xy.append((robot.x_cm, robot.y_cm))
    v = step_speeds(np.array(xy), cfg.dt_s)[1:]
    return {"bursts": lead.bursts, "corners": len(lead.corners_visited), "p25": float(np.percentile(v, 25)),
            "p50": float(np.median(v)), "p75": float(np.percentile(v, 75)), "p90": float(np.percentile(v, 90)),
            "below_1": float(np.mean(v < 1.0)), "max": float(v.max()),
            "s_per_burst": seconds / lead.bursts if lead.bursts else math.inf}


def simulate(cfg, n: int, seed: int) -> dict[str, list]:
    """``n`` experiment-1 trials (controller.insilico.plan_trials, competent and fixed alternating): per mode,
    the approach rows and the count rows of each trial."""
    from controller.insilico import plan_trials
    from controller.sim import compiled_trial
    from controller.trial_log import Stage

    out: dict[str, list] = {}
    for spec in plan_trials("fixed", n, seed, None):
        run, rec = compiled_trial.run_seeded(cfg, spec.mode, spec.seed)
        keep = rec["stage"] == Stage.TRIAL
        ph = rec["phase"][keep]
        rows = approach_rows(ph, rec["carefulness"][keep], rec["fish"][keep, :2], rec["robot"][keep, :2], run.dt_s,
                             cfg)
        out.setdefault(spec.mode, []).append((rows, count_rows(ph, run.dt_s)))
    return out


def _parse_set(items: list[str]) -> dict:
    over: dict = {}
    for item in items:
        key, value = item.split("=", 1)
        section, name = key.split(".", 1)
        over.setdefault(section, {})[name] = json.loads(value)
    return over


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=40, help="simulated experiment-1 trials (competent and fixed)")
    ap.add_argument("--seed", type=int, default=2_500_000)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=JSON")
    args = ap.parse_args(argv)
    cfg = load_config(None, _parse_set(args.set) or None)
    keys = ("dur", "d0", "d1", "robot", "of_cap", "stand", "fish", "fish_still")
    sim = simulate(cfg, args.trials, args.seed)
    print(f"{args.trials} experiment-1 trials from seed {args.seed}; approach phases by their mean carefulness "
          "(medians; the phase cut by the trial's end left out)")
    print("| mode | carefulness | phases | duration (s) | distance at start / at hand-over (cm) | robot speed (cm/s) "
          "| of the cap | robot standing | fish speed (cm/s) | fish still |")
    print("| --- |" + " --- |" * 9)
    for mode, trials in sim.items():
        rows = [r for rs, _ in trials for r in rs]
        for lo, hi in zip(BINS[:-1], BINS[1:]):
            b = [r for r in rows if (lo < r["a"] <= hi) or (lo == 0.0 and r["a"] == 0.0)]
            if not b:
                continue
            m = {k: float(np.nanmedian([r[k] for r in b])) for k in keys}
            print(f"| {mode} | {lo:.1f}-{hi:.1f} | {len(b)} | {m['dur']:.1f} | {m['d0']:.1f} / {m['d1']:.1f} | "
                  f"{m['robot']:.1f} | {m['of_cap']:.2f} | {m['stand']:.2f} | {m['fish']:.1f} | {m['fish_still']:.2f} |")
    print()
    print("| mode | leads per trial | lead median (s) | leads < 2 / 3 / 5 s | approaches per trial, duration (s): "
          + " / ".join(f"joined through leads < {g:g} s" for g in JOIN_GAPS_S) + " |")
    print("| --- |" + " --- |" * 4)
    for mode, trials in sim.items():
        leads = np.array([x for _, c in trials for x in c["leads"]])
        joins = " / ".join(f"{np.median([c[g][0] for _, c in trials]):.1f}, {np.nanmedian([c[g][1] for _, c in trials]):.1f}"
                           for g in JOIN_GAPS_S)
        print(f"| {mode} | {len(leads) / len(trials):.1f} | {np.median(leads):.1f} | "
              f"{np.mean(leads < 2):.2f} / {np.mean(leads < 3):.2f} / {np.mean(leads < 5):.2f} | {joins} |")
    print()
    la = lead_alone(cfg)
    print(f"the robot alone in a lead for 60 s: {la['bursts']} bursts ({la['s_per_burst']:.1f} s each), "
          f"{la['corners']} corners, speed p25/p50/p75/p90 {la['p25']:.1f} / {la['p50']:.1f} / {la['p75']:.1f} / "
          f"{la['p90']:.1f} cm/s, max {la['max']:.1f}, below 1 cm/s in {la['below_1']:.2f} of the steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
