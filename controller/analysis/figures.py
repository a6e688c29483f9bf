"""The paper's figures for one experiment (docs/method.md §9, docs/analysis.md), as SVG, from the same
trial records as :func:`controller.analysis.results.experiment_results` (the records it used and its
results object).

    avoidance    avoidance score over trial time per mode, mean with a 68 % confidence band (Figure 3)
    follow       mean follow time over the approach index (first 15), approach counts as bars above,
                 the per-trial follow totals as half-violins with medians and the Mann-Whitney P (Figure 4)
    approaches   approaches needed for following of at least X s, over X, per mode, with linear
                 regressions; marginals: trials reaching X (top), approaches per trial (right) (Figure 5)
    episodes     follow episodes over their start time, and episode duration over start time (SI)
    speeds       robot and fish speed in approach over the approach index, per-trial means as violins (SI)
    carefulness  carefulness values per mode as 10-bin frequencies against the reference distribution (SI)

A figure without the data it needs (0 or 1 trials, all-equal values) still renders and says what is
missing. Matplotlib with the Agg backend, no display needed.
"""

from __future__ import annotations

import io
import threading
from collections.abc import Callable, Sequence

import numpy as np

from controller.analysis.results import MAX_APPROACH_INDEX, NO_TRIAL, approaches_for_following
from controller.analysis.series import follow_duration_grid
from controller.analysis.stats import format_p

COLOURS = ("#e6820e", "#1f6fb4")  # the first mode (competent) orange, the control blue, as in the paper
FIGURES = ("avoidance", "follow", "approaches", "episodes", "speeds", "carefulness")
TITLES = {
    "avoidance": "Avoidance score over trial time",
    "follow": "Follow time over the approach index",
    "approaches": "Approaches needed for following",
    "episodes": "Follow episodes over their start time",
    "speeds": "Speeds in approach phases",
    "carefulness": "Carefulness values against the reference distribution",
}


_FORMAT = threading.local()  # the format render() asked for: "svg" or "png"
# pyplot and rc_context are process-global: one figure at a time (a service renders from several threads)
_RENDER_LOCK = threading.Lock()


def _pyplot():
    """matplotlib's pyplot on the Agg backend, imported at the first figure: importing it costs about 0.4 s,
    which every start of the service (it imports this module for the results routes) would pay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _svg(fig) -> bytes:
    plt = _pyplot()
    buf = io.BytesIO()
    fmt = getattr(_FORMAT, "value", "svg")
    fig.savefig(buf, format=fmt, bbox_inches="tight", dpi=110,
                metadata={"Date": None} if fmt == "svg" else None)
    plt.close(fig)
    return buf.getvalue()


def _colour(mode: str, modes: Sequence[str]) -> str:
    return COLOURS[list(modes).index(mode) % 2] if mode in modes else "#555"


def _message(fig, ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=11, color="#555")


def _p_text(results: dict, key: str) -> str:
    c = results.get("comparison", {}).get(key)
    if not c or "P" not in c:
        return "Mann-Whitney U: too few trials"
    return f"Mann-Whitney U={c['U']:g}, {format_p(c['P'])}"


def _groups(records: Sequence[dict], modes: Sequence[str]) -> dict[str, list[dict]]:
    return {m: [r for r in records if r["mode"] == m] for m in modes}


def _label(mode: str, n: int) -> str:
    return f"{mode} (N={n})"


def _mean_band(rows: list[list[float | None]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and 68 % confidence band (mean +- one standard error) per column of ragged rows."""
    n = max(len(r) for r in rows)
    a = np.full((len(rows), n), np.nan)
    for i, r in enumerate(rows):
        a[i, :len(r)] = [np.nan if v is None else v for v in r]
    count = np.isfinite(a).sum(axis=0)
    mean = np.array([np.nanmean(c) if k else np.nan for c, k in zip(a.T, count)])
    sd = np.array([np.nanstd(c, ddof=1) if k > 1 else 0.0 for c, k in zip(a.T, count)])
    se = np.where(count > 0, sd / np.sqrt(np.maximum(count, 1)), np.nan)
    return mean, mean - se, mean + se


def fig_avoidance(records, modes, results) -> bytes:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4))
    drawn = False
    for m, rs in _groups(records, modes).items():
        rows = [r["series"]["avoidance"] for r in rs if r.get("series") and r["series"]["avoidance"]]
        if not rows:
            continue
        bin_s = rs[0]["series"]["avoidance_bin_s"]
        mean, lo, hi = _mean_band(rows)
        t_min = (np.arange(len(mean)) + 0.5) * bin_s / 60.0
        ax.plot(t_min, mean, color=_colour(m, modes), label=_label(m, len(rows)))
        ax.fill_between(t_min, lo, hi, color=_colour(m, modes), alpha=0.25, linewidth=0)
        drawn = True
    ax.set_xlabel("trial time (min)")
    ax.set_ylabel("avoidance score (0-1)")
    ax.set_title(f"{TITLES['avoidance']}\nmean, 68 % confidence band; per-trial means: {_p_text(results, 'avoidance_mean')}",
                 fontsize=10)
    if drawn:
        ax.legend(frameon=False)
    else:
        _message(fig, ax, NO_TRIAL if not records else "no avoidance scores in these trials")
    return _svg(fig)


def _half_violin(ax, values, x, colour, left: bool) -> None:
    v = np.asarray(values, dtype=float)
    if v.size >= 2 and np.ptp(v) > 0:
        parts = ax.violinplot([v], positions=[x], showextrema=False, widths=0.8)
        for body in parts["bodies"]:
            verts = body.get_paths()[0].vertices
            verts[:, 0] = np.clip(verts[:, 0], -np.inf, x) if left else np.clip(verts[:, 0], x, np.inf)
            body.set_facecolor(colour)
            body.set_alpha(0.45)
    ax.scatter(np.full(v.size, x + (0.12 if left else -0.12)), v, s=8, color=colour, alpha=0.7)
    if v.size:
        ax.scatter([x], [np.median(v)], s=60, color=colour, edgecolor="black", zorder=3)


def fig_follow(records, modes, results) -> bytes:
    plt = _pyplot()
    fig = plt.figure(figsize=(8, 4.8))
    gs = fig.add_gridspec(2, 2, height_ratios=(1, 3), width_ratios=(3, 1.2), hspace=0.08, wspace=0.3)
    bars, ax, vio = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[:, 1])
    groups = _groups(records, modes)
    k = np.arange(1, MAX_APPROACH_INDEX + 1)
    width = 0.8 / max(1, len(modes))
    for j, (m, rs) in enumerate(groups.items()):
        per = [r["summary"].get("follow_by_approach_s") or [] for r in rs]
        counts = np.array([sum(1 for p in per if len(p) >= i) for i in k])
        means = np.array([np.mean([p[i - 1] for p in per if len(p) >= i]) if c else np.nan for i, c in zip(k, counts)])
        bars.bar(k + (j - (len(modes) - 1) / 2) * width, counts, width=width, color=_colour(m, modes))
        if rs:
            ax.plot(k, means, "o-", color=_colour(m, modes), label=_label(m, len(rs)), markersize=4)
        totals = [r["summary"].get("follow_total_s") for r in rs if r["summary"].get("follow_total_s") is not None]
        _half_violin(vio, totals, 0.0, _colour(m, modes), left=(j == 0))
    bars.set_ylabel("approaches\n(trials)")
    bars.tick_params(labelbottom=False)
    ax.set_xlabel("approach index")
    ax.set_ylabel("mean follow time after the approach (s)")
    ax.set_xlim(0.5, MAX_APPROACH_INDEX + 0.5)
    vio.set_xticks([])
    vio.set_ylabel("follow time per trial (s)")
    vio.set_xlabel(_p_text(results, "follow_total_s"), fontsize=8)
    fig.suptitle(TITLES["follow"] + " (first 15 approaches)", fontsize=11)
    if records:
        ax.legend(frameon=False, fontsize=8)
    else:
        _message(fig, ax, NO_TRIAL)
    return _svg(fig)


def fig_approaches(records, modes, results) -> bytes:
    plt = _pyplot()
    fig = plt.figure(figsize=(8, 5))
    gs = fig.add_gridspec(2, 2, height_ratios=(1, 3), width_ratios=(4, 1), hspace=0.08, wspace=0.08)
    ax = fig.add_subplot(gs[1, 0])
    top, right = fig.add_subplot(gs[0, 0], sharex=ax), fig.add_subplot(gs[1, 1], sharey=ax)
    longest = max([r["series"]["duration_s"] for r in records if r.get("series")], default=600.0)
    grid = np.asarray(follow_duration_grid(max(longest, 10.0)))
    drawn = False
    reached = 0.0
    for j, (m, rs) in enumerate(_groups(records, modes).items()):
        c = _colour(m, modes)
        need = approaches_for_following([r.get("series") for r in rs], grid)
        xs = [x for row in need for x, v in zip(grid, row) if v is not None]
        ys = [v for row in need for v in row if v is not None]
        top.plot(grid, [sum(1 for row in need if row[i] is not None) for i in range(len(grid))], color=c)
        counts = [r["summary"].get("approach_count") for r in rs if r["summary"].get("approach_count") is not None]
        if counts:
            right.hist(counts, bins=min(15, max(1, len(set(counts)))), orientation="horizontal", color=c, alpha=0.5)
        if not ys:
            continue
        drawn = True
        reached = max(reached, max(xs))
        jitter = (j - 0.5) * 2.0
        ax.scatter(np.asarray(xs) + jitter, ys, s=6, alpha=0.35, color=c)
        if len(set(xs)) >= 2:
            slope, icpt = np.polyfit(xs, ys, 1)
            span = np.array([min(xs), max(xs)])
            ax.plot(span, icpt + slope * span, color=c, label=f"{_label(m, len(rs))}: {slope * 60:.2g} approaches per min of following")
        else:
            ax.scatter([], [], color=c, label=_label(m, len(rs)))
    top.set_ylabel("trials\nreaching X")
    top.tick_params(labelbottom=False)
    right.set_xlabel("trials")
    right.tick_params(labelleft=False)
    right.set_title(_p_text(results, "approach_count"), fontsize=7)
    ax.set_xlabel("following of at least X (s)")
    ax.set_ylabel("approaches before")
    fig.suptitle(TITLES["approaches"], fontsize=11)
    if drawn:
        ax.legend(frameon=False, fontsize=8)
        ax.set_xlim(0, reached + grid[0] * 2)
    else:
        groups = ", ".join(_label(m, len(rs)) for m, rs in _groups(records, modes).items())
        _message(fig, ax, NO_TRIAL if not records else f"no trial with following yet: {groups}")
    return _svg(fig)


def fig_episodes(records, modes, results) -> bytes:
    plt = _pyplot()
    fig, (h, s) = plt.subplots(1, 2, figsize=(9, 3.8))
    drawn = False
    longest_min = max([r["series"]["duration_s"] for r in records if r.get("series")], default=600.0) / 60.0
    bins = np.arange(0.0, np.ceil(max(longest_min, 1.0)) + 1.0, 1.0 if longest_min > 3 else 0.25)
    for m, rs in _groups(records, modes).items():
        eps = [e for r in rs if r.get("series") for e in r["series"]["follow_episodes_s"]]
        if not eps:
            continue
        drawn = True
        starts = np.array([a for a, _ in eps]) / 60.0
        dur = np.array([b - a for a, b in eps])
        h.hist(starts, bins=bins, color=_colour(m, modes), alpha=0.5,
               label=f"{m} ({len(eps)} episodes, N={len(rs)} trials)")
        s.scatter(starts, dur, s=12, color=_colour(m, modes), alpha=0.7)
    p = results.get("pooled", {})
    h.set_xlabel("start time in the trial (min)")
    h.set_ylabel("follow episodes")
    s.set_xlabel("start time in the trial (min)")
    s.set_ylabel("episode duration (s)")
    h.axvline(3.0, color="#888", linestyle=":")
    s.axvline(3.0, color="#888", linestyle=":")
    fig.suptitle(f"{TITLES['episodes']}: {p.get('episodes_first_3_min', 0)} of {p.get('episodes', 0)} began "
                 "in the first 3 min", fontsize=11)
    if drawn:
        h.legend(frameon=False, fontsize=8)
    else:
        for a in (h, s):
            _message(fig, a, NO_TRIAL if not records else "no follow episode yet")
    return _svg(fig)


def fig_speeds(records, modes, results) -> bytes:
    plt = _pyplot()
    fig = plt.figure(figsize=(8, 6))
    gs = fig.add_gridspec(2, 2, width_ratios=(3, 1.2), hspace=0.35, wspace=0.3)
    k = np.arange(1, MAX_APPROACH_INDEX + 1)
    for row, (who, key, summary_key) in enumerate((("robot", "approach_robot_speed_cm_s", "robot_speed_approach_mean"),
                                                   ("fish", "approach_fish_speed_cm_s", "fish_speed_approach_mean"))):
        ax, vio = fig.add_subplot(gs[row, 0]), fig.add_subplot(gs[row, 1])
        drawn = False
        for j, (m, rs) in enumerate(_groups(records, modes).items()):
            per = [[v for v in r["series"][key]] for r in rs if r.get("series")]
            means = []
            for i in k:
                vals = [p[i - 1] for p in per if len(p) >= i and p[i - 1] is not None]
                means.append(np.mean(vals) if vals else np.nan)
            if np.isfinite(means).any():
                ax.plot(k, means, "o-", markersize=3, color=_colour(m, modes), label=_label(m, len(rs)))
                drawn = True
            trial_means = [r["summary"].get(summary_key) for r in rs if r["summary"].get(summary_key) is not None]
            _half_violin(vio, trial_means, 0.0, _colour(m, modes), left=(j == 0))
        ax.set_ylabel(f"{who} speed in approach (cm/s)")
        ax.set_xlabel("approach index")
        vio.set_xticks([])
        vio.set_ylabel("per-trial mean (cm/s)")
        vio.set_xlabel(_p_text(results, summary_key), fontsize=8)
        if drawn:
            ax.legend(frameon=False, fontsize=8)
        else:
            _message(fig, ax, NO_TRIAL if not records else "no approach phase yet")
    fig.suptitle(TITLES["speeds"], fontsize=11)
    return _svg(fig)


def fig_carefulness(records, modes, results, reference: Sequence[float] | None = None) -> bytes:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    centres = np.arange(10) * 0.1 + 0.05
    groups = [(m, results.get("carefulness", {}).get(m) or {}) for m in modes]
    width = 0.08 / (len(groups) + (1 if reference is not None else 0))
    i = 0
    if reference is not None:
        w = np.asarray(reference, dtype=float)
        ax.bar(centres - 0.04 + width / 2, w / w.sum(), width=width, color="#999", label="reference distribution")
        i = 1
    drawn = False
    for m, d in groups:
        if d.get("frequencies"):
            n = results.get("N", {}).get(m, 0)
            ax.bar(centres - 0.04 + width * (i + 0.5), d["frequencies"], width=width, color=_colour(m, modes),
                   label=f"{_label(m, n)}, mean {d['mean']:.2f}")
            drawn = True
        i += 1
    ax.set_xticks(np.arange(11) * 0.1)
    ax.set_xlabel("carefulness (bins [0, .1], (.1, .2], ... (.9, 1])")
    ax.set_ylabel("normalised frequency")
    ax.set_title(TITLES["carefulness"] + f"\nper-trial means: {_p_text(results, 'carefulness_mean')}", fontsize=10)
    ax.legend(frameon=False, fontsize=8)
    if not drawn:
        _message(fig, ax, NO_TRIAL if not records else "no carefulness values in these trials")
    return _svg(fig)


RENDER: dict[str, Callable] = {
    "avoidance": fig_avoidance, "follow": fig_follow, "approaches": fig_approaches,
    "episodes": fig_episodes, "speeds": fig_speeds, "carefulness": fig_carefulness,
}


def render(name: str, records: Sequence[dict], modes: Sequence[str], results: dict,
           reference: Sequence[float] | None = None, fmt: str = "svg") -> bytes:
    """One figure as SVG (or PNG) bytes. ``records``: the trials the results used (with summary and series)."""
    plt = _pyplot()
    if name not in RENDER:
        raise KeyError(f"no figure {name!r}; the figures are {', '.join(FIGURES)}")
    if fmt not in ("svg", "png"):
        raise ValueError(f"figure format must be svg or png, not {fmt!r}")
    with _RENDER_LOCK, plt.rc_context({"svg.fonttype": "none", "font.size": 9}):
        _FORMAT.value = fmt
        if name == "carefulness":
            return fig_carefulness(records, modes, results, reference)
        return RENDER[name](records, modes, results)


def used_records(records: Sequence[dict], results: dict) -> list[dict]:
    """The records the results used (those in its trial table)."""
    ids = {r["trial_id"] for r in results["trials"]}
    return [r for r in records if r["trial_id"] in ids]
