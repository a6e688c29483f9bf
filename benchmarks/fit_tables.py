"""The tables of benchmarks/fit_population.py: the simulated medians beside the paper's (docs/method.md §9), the
pooled figures, and the studies of the paper's size drawn from the simulated trials with the count of the
19 medians inside their central 95 % and the direction shares (docs/guppy-model.md, "Fitted to the paper")."""

from __future__ import annotations

import numpy as np

from controller.analysis import paper_reference as paper

MEASURES = (
    ("carefulness_mean", "mean carefulness"),
    ("approach_duration_mean_s", "approach duration (s)"),
    ("approach_count", "approaches per trial"),
    ("avoidance_mean", "avoidance score"),
    ("follow_mean_s", "mean follow episode (s)"),
    ("robot_speed_approach_mean", "robot speed in approach (cm/s)"),
)


def per_trial_values(trials: list[dict], mode: str, key: str) -> list[float]:
    """The per-trial values of ``key`` over the trials of ``mode`` (trials without one left out)."""
    return [t[key] for t in trials if t.get("mode") == mode and t.get(key) is not None]


def medians(trials: list[dict], mode: str) -> dict[str, float | None]:
    out = {}
    for key, _ in MEASURES:
        v = per_trial_values(trials, mode, key)
        out[key] = float(np.median(v)) if v else None
    return out


def tolerance(experiment: str) -> tuple[float, float]:
    """The target's tolerance: experiment 1 is fitted, the others held out."""
    return paper.FITTED_TOLERANCE if experiment == "E1" else paper.HELD_OUT_TOLERANCE


def pooled(trials: list[dict]) -> dict[str, float]:
    duration = sum(t.get("duration_s") or 0.0 for t in trials)
    follow = sum(t.get("follow_total_s") or 0.0 for t in trials)
    n_ep = n_early = 0
    t_early = 0.0
    for t in trials:
        t0 = t.get("left_start_box_s") or 0.0
        for a, b in t.get("follow_episodes", []):
            n_ep += 1
            if a - t0 < paper.FIRST_MINUTES_S:
                n_early += 1
                t_early += b - a
    return {
        "follow_fraction": follow / duration if duration else 0.0,
        "episodes_first_3_min": n_early / n_ep if n_ep else 0.0,
        "duration_first_3_min": t_early / follow if follow else 0.0,
        "episodes": n_ep,
    }


def careful_distribution(trials: list[dict]) -> np.ndarray:
    h = np.zeros(10)
    for t in trials:
        if t.get("mode") == "competent":
            h += np.asarray(t["careful_hist"], dtype=float)
    return h / h.sum() if h.sum() else h


def histogram_distance(p: np.ndarray, q: np.ndarray) -> float:
    """Wasserstein distance between two distributions over the bin centres 0.05 .. 0.95."""
    q = np.asarray(q, float) / np.sum(q)
    return float(np.sum(np.abs(np.cumsum(p) - np.cumsum(q))) * 0.1)

def fmt(v: float | None, key: str) -> str:
    if v is None:
        return "-"
    if key in paper.SCORES:
        return f"{v:.2f}"
    return f"{v:.1f}" if abs(v) < 100 else f"{v:.0f}"


def table(results: dict[str, list[dict]]) -> str:
    """The side-by-side table: paper vs simulated medians, E1 fitted, E2 held out."""
    lines = []
    head = "| per-trial median |"
    sep = "| --- |"
    for ex in results:
        ctrl = paper.CONTROL[ex]
        kind = "fitted" if ex == "E1" else "held out"
        head += f" paper {ex} competent / {ctrl} | Tankside {ex} ({kind}) |"
        sep += " --- | --- |"
    lines += [head, sep]
    sims = {ex: {m: medians(trials, m) for m in ("competent", paper.CONTROL[ex])} for ex, trials in results.items()}
    for key, label in MEASURES:
        row = f"| {label} |"
        for ex in results:
            ctrl = paper.CONTROL[ex]
            ref = paper.EXPERIMENTS[ex]
            tol = tolerance(ex)
            sim = {m: sims[ex][m][key] for m in ("competent", ctrl)}
            marks = []
            for m in ("competent", ctrl):
                ok = paper.constant_by_design(key, m) or paper.within(key, sim[m], ref[m][key], tol)
                marks.append("" if ok else "*")
            direction = (sim["competent"] is not None and sim[ctrl] is not None
                         and (sim["competent"] - sim[ctrl]) * (ref["competent"][key] - ref[ctrl][key]) > 0)
            row += (f" {fmt(ref['competent'][key], key)} / {fmt(ref[ctrl][key], key)} |"
                    f" {fmt(sim['competent'], key)}{marks[0]} / {fmt(sim[ctrl], key)}{marks[1]}"
                    f"{'' if direction else ' (direction!)'} |")
        lines.append(row)
    every = [t for trials in results.values() for t in trials]
    pool = pooled(every)
    lines.append("")
    lines.append(f"pooled over {len(every)} simulated trials ({', '.join(results)}): following "
                 f"{100 * pool['follow_fraction']:.0f} % of the trial time (paper 27 %); "
                 f"{pool['episodes_first_3_min'] * pool['episodes']:.0f} of {pool['episodes']} episodes "
                 f"({100 * pool['episodes_first_3_min']:.0f} %) began in the first 3 min (paper 104 of 197, 53 %), "
                 f"{100 * pool['duration_first_3_min']:.0f} % of the following time (paper 74 %)")
    if "E1" in results:
        d = careful_distribution(results["E1"])
        ref = np.asarray(paper.CAREFULNESS_REFERENCE) / np.sum(paper.CAREFULNESS_REFERENCE)
        lines.append("competent carefulness over the E1 trials, bins of 0.1, simulated vs pre-trial reference: "
                     + " ".join(f"{a:.2f}/{b:.2f}" for a, b in zip(d, ref))
                     + f"; Wasserstein {histogram_distance(d, ref):.3f}")
    lines.append("* outside the target (fitted: 25 %, 0.07 for scores; held out: 40 %, 0.1 for scores); "
                 "'direction!': competent-vs-control difference opposite to the paper's")
    if "E1" in results and "E2" in results:
        lines += conflict_lines()
    return "\n".join(lines)


def conflict_lines() -> list[str]:
    """The competent robot's targets that one population cannot meet in both experiments in expectation."""
    labels = dict(MEASURES)
    out = []
    for key, c in paper.competent_target_conflicts().items():
        (a0, a1), (b0, b1) = c["E1"], c["E2"]
        common = ("they do not meet, so one population meets both only by the scatter of a paper-sized study"
                  if c["common"] is None else f"they meet only at {c['common'][0]:.2f}-{c['common'][1]:.2f}")
        out.append(f"the same competent robot, two targets: {labels.get(key, key)} within "
                   f"{a0:.2f}-{a1:.2f} (E1, fitted) and {b0:.2f}-{b1:.2f} (E2, held out): {common}")
    return out


# the direction targets: the share of paper-sized studies with the paper's sign of competent minus control
DIRECTION_TARGETS = {("E1", "follow_mean_s"): 0.8, ("E1", "approach_count"): 0.8, ("E1", "avoidance_mean"): 0.8,
                     ("E2", "follow_mean_s"): 0.6, ("E2", "approach_count"): 0.6}
DIRECTION_TARGET_OTHERS = 0.5
COUNTED = tuple(key for key, _ in MEASURES if key != "robot_speed_approach_mean")  # the 19 medians' measures


def paper_sized_checks(results: dict[str, list[dict]], replicates: int, seed: int, central: float = 0.95) -> dict:
    """paper_reference.paper_sized_check for every experiment and measure: {(experiment, key): check}. Studies
    of the paper's size: 23 + 23 fish in experiment 1, 20 + 20 in experiment 2, drawn from the simulated pools."""
    out = {}
    for ex, trials in results.items():
        ctrl = paper.CONTROL[ex]
        n1, n2 = (paper.TRIALS[ex] + 1) // 2, paper.TRIALS[ex] // 2
        ref = paper.EXPERIMENTS[ex]
        for key, _ in MEASURES:
            pools = [per_trial_values(trials, m, key) for m in ("competent", ctrl)]
            if pools[0] and pools[1]:
                out[(ex, key)] = paper.paper_sized_check(
                    key, pools[0], pools[1], ref["competent"][key], ref[ctrl][key], n1, n2, tolerance(ex),
                    replicates, seed, fixed_control=paper.constant_by_design(key, ctrl), central=central)
    return out


def studies_table(results: dict[str, list[dict]], replicates: int, seed: int, central: float = 0.95) -> str:
    """The issue's table: per experiment, mode and measure the paper's median, the simulated population's, the
    central ``central`` range of the medians of paper-sized studies drawn from it and whether the paper's
    median is inside; the count of the 19 medians inside (the fixed robot's carefulness is set, not measured;
    the robot's speed is shown, not counted); then the share of studies with the paper's direction, fitted
    (E1) and held-out (E2) columns, against the issue's targets."""
    checks = paper_sized_checks(results, replicates, seed, central)
    pct = f"{100 * central:.0f} %"
    lines = [f"| experiment: per-trial median | paper | simulated population | {pct} of paper-sized studies | inside? |",
             "| --- | --- | --- | --- | --- |"]
    inside = {ex: [0, 0] for ex in results}
    for ex in results:
        ctrl = paper.CONTROL[ex]
        kind = "fitted" if ex == "E1" else "held out"
        for mode, name in (("competent", "competent"), ("control", ctrl)):
            for key, label in MEASURES:
                c = checks.get((ex, key))
                if c is None or paper.constant_by_design(key, name):
                    continue
                r = c[mode]
                counted = key in COUNTED
                if counted:
                    inside[ex][1] += 1
                    inside[ex][0] += bool(r["plausible"])
                verdict = ("yes" if r["plausible"] else "**no**") + ("" if counted else " (not counted)")
                lines.append(f"| {ex} ({kind}) {name}: {label} | {fmt(paper.EXPERIMENTS[ex][name][key], key)} | "
                             f"{fmt(r['population'], key)} | {fmt(r['lo'], key)}-{fmt(r['hi'], key)} | {verdict} |")
    total = sum(v[0] for v in inside.values())
    of = sum(v[1] for v in inside.values())
    lines.append(f"{total} of {of} paper medians inside the central {pct} of {replicates} paper-sized studies ("
                 + ", ".join(f"{ex}: {v[0]} of {v[1]}" for ex, v in inside.items())
                 + "); fish drawn with replacement from the simulated trials")
    lines.append("")
    head = "| difference, competent vs control (paper's sign) |"
    sep = "| --- |"
    for ex in results:
        head += f" {ex} ({'fitted' if ex == 'E1' else 'held out'}): share of studies (target) |"
        sep += " --- |"
    lines += [head, sep]
    met = n_dir = 0
    for key, label in MEASURES:
        if key not in COUNTED:
            continue
        row = f"| {label} |"
        for ex in results:
            c = checks.get((ex, key))
            ref = paper.EXPERIMENTS[ex]
            if c is None or c["direction"] is None:
                row += " - |"
                continue
            sign = "competent higher" if ref["competent"][key] > ref[paper.CONTROL[ex]][key] else "competent lower"
            want = DIRECTION_TARGETS.get((ex, key), DIRECTION_TARGET_OTHERS)
            ok = c["direction"] >= want
            met += ok
            n_dir += 1
            row += f" {c['direction']:.2f} ({sign}; >= {want:.2f}{'' if ok else ', **missed**'}) |"
        lines.append(row)
    lines.append(f"{met} of {n_dir} differences in the paper's direction in at least their target share of studies")
    return "\n".join(lines)
