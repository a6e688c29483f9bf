"""Compare two sets of track files by the distributions a fish model is judged on.

For every fish of every file (the robot only as the other individual):

    speed            |p_t - p_{t-1}| / dt                                     cm/s
    heading_change   wrapped difference of the heading per step               degrees per step
    wall_distance    distance to the nearest wall                             cm
    iid              distance between individuals (every pair of entities)    cm
    follow           (p_i(t+1) - p_i(t)) . u_ij(t) / dt: how fast fish i moves towards individual j,
                     u_ij the unit vector from i to j (the docs/method.md §3 approach speed d, over all pairs)  cm/s
    position_x/_y    position in the tank                                     cm

The two sets are compared quantity by quantity with the 1-D Wasserstein distance
(scipy.stats.wasserstein_distance, in the quantity's unit). "Follow over distance" is also shown as
the mean follow per distance bin (plots and JSON).

Sampling rates: per-step quantities depend on the step, so both sets are brought to one rate first, by
default the lower of the rates present (``rate_hz`` overrides). A track at another rate is resampled by
linear interpolation in time of x and y; orientations are interpolated as (cos, sin) vectors and
normalised. A NaN sample makes the interpolated samples next to it NaN; NaN values are left out of
every distribution.

Our own files are evaluated over the trial proper (stage TRIAL: from leaving the start box to the end);
foreign files over their whole length.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.stats import wasserstein_distance

from controller.trial_log import Stage
from controller.tracks import Entity, Track

QUANTITIES: list[tuple[str, str, str]] = [
    ("speed", "cm/s", "speed"),
    ("heading_change", "deg/step", "heading change per step"),
    ("wall_distance", "cm", "distance to the nearest wall"),
    ("iid", "cm", "distance between individuals"),
    ("follow", "cm/s", "follow (approach speed towards the other)"),
    ("position_x", "cm", "position x"),
    ("position_y", "cm", "position y"),
]
IID_BINS_CM = np.arange(0.0, 145.0, 5.0)  # follow-over-distance bins (the tank's diagonal is ~141 cm)


# ------------------------------------------------------------------------------------------- resampling
def resample_entity(e: Entity, rate_from_hz: float, rate_to_hz: float) -> Entity:
    """Linear interpolation of one entity's positions and orientations to another rate."""
    n = len(e.positions)
    if n == 0 or abs(rate_from_hz - rate_to_hz) < 1e-9:
        return e
    t_old = np.arange(n) / rate_from_hz
    t_new = np.arange(0.0, t_old[-1] + 1e-9, 1.0 / rate_to_hz)

    def interp(a: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t_new, t_old, a[:, k]) for k in range(a.shape[1])], axis=1)

    pos = interp(e.positions)
    ori = interp(e.orientations)
    with np.errstate(invalid="ignore", divide="ignore"):
        ori = ori / np.hypot(ori[:, 0], ori[:, 1])[:, None]
    return Entity(e.name, e.category, pos, ori)


# ------------------------------------------------------------------------------------------- quantities
def _speed(p: np.ndarray, dt: float) -> np.ndarray:
    return np.hypot(*(p[1:] - p[:-1]).T) / dt


def _heading_change_deg(o: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Per-step heading change from the orientation vectors (from the motion where they are missing)."""
    h = np.arctan2(o[:, 1], o[:, 0])
    if np.isnan(h).all() and len(p) > 1:  # no orientations at all: the direction of motion
        d = p[1:] - p[:-1]
        h = np.concatenate(([np.nan], np.arctan2(d[:, 1], d[:, 0])))
    dh = np.diff(h)
    return np.degrees((dh + np.pi) % (2 * np.pi) - np.pi)


def track_values(track: Track, rate_hz: float, half_size_cm: tuple[float, float]) -> dict[str, np.ndarray]:
    """The per-sample values of every quantity for one track, at ``rate_hz`` (NaN removed)."""
    ents = track.entities
    stage = (track.tankside or {}).get("stage")
    if stage is not None and len(stage) and (stage == Stage.TRIAL).any():  # ours: the trial proper only
        idx = np.flatnonzero(stage == Stage.TRIAL)
        s0, s1 = int(idx[0]), int(idx[-1]) + 1
        ents = {n: Entity(n, e.category, e.positions[s0:s1], e.orientations[s0:s1]) for n, e in ents.items()}
    ents = {name: resample_entity(e, track.frequency_hz, rate_hz) for name, e in ents.items()}
    dt = 1.0 / rate_hz
    hx, hy = half_size_cm
    out: dict[str, list[np.ndarray]] = {q: [] for q, _, _ in QUANTITIES}
    out["follow_iid"] = []
    names = list(ents)
    for name in names:
        e = ents[name]
        if e.category != "fish":
            continue
        p = e.positions
        out["speed"].append(_speed(p, dt))
        out["heading_change"].append(_heading_change_deg(e.orientations, p))
        out["wall_distance"].append(np.minimum(hx - np.abs(p[:, 0]), hy - np.abs(p[:, 1])))
        out["position_x"].append(p[:, 0])
        out["position_y"].append(p[:, 1])
        for other in names:
            if other == name:
                continue
            q = ents[other].positions
            m = min(len(p), len(q))
            rel = q[: m - 1] - p[: m - 1]
            dist = np.hypot(rel[:, 0], rel[:, 1])
            with np.errstate(invalid="ignore", divide="ignore"):
                f = ((p[1:m] - p[: m - 1]) * rel).sum(axis=1) / dist / dt
            out["follow"].append(f)
            out["follow_iid"].append(dist)
    for i, a in enumerate(names):  # unordered pairs of all entities
        for b in names[i + 1:]:
            pa, pb = ents[a].positions, ents[b].positions
            m = min(len(pa), len(pb))
            out["iid"].append(np.hypot(*(pa[:m] - pb[:m]).T))
    vals = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in out.items()}
    keep = np.isfinite(vals["follow"]) & np.isfinite(vals["follow_iid"])
    vals["follow"], vals["follow_iid"] = vals["follow"][keep], vals["follow_iid"][keep]
    for k in [q for q, _, _ in QUANTITIES if q != "follow"]:
        vals[k] = vals[k][np.isfinite(vals[k])]
    return vals


def set_values(tracks: list[Track], rate_hz: float, default_size_cm: tuple[float, float]) -> dict[str, np.ndarray]:
    per = []
    for t in tracks:
        size = t.attrs.get("world_size_cm", default_size_cm)
        try:
            hx, hy = float(size[0]) / 2, float(size[1]) / 2
        except (TypeError, IndexError, ValueError):
            hx, hy = default_size_cm[0] / 2, default_size_cm[1] / 2
        per.append(track_values(t, rate_hz, (hx, hy)))
    keys = [q for q, _, _ in QUANTITIES] + ["follow_iid"]
    return {k: np.concatenate([v[k] for v in per]) if per else np.zeros(0) for k in keys}


def follow_over_distance(follow: np.ndarray, iid: np.ndarray, bins: np.ndarray = IID_BINS_CM) -> np.ndarray:
    """Mean follow (cm/s) per distance bin; NaN for empty bins."""
    idx = np.digitize(iid, bins) - 1
    out = np.full(len(bins) - 1, np.nan)
    for k in range(len(bins) - 1):
        sel = idx == k
        if sel.any():
            out[k] = float(follow[sel].mean())
    return out


# ------------------------------------------------------------------------------------------- comparison
@dataclass
class Row:
    name: str
    unit: str
    title: str
    n_a: int
    n_b: int
    median_a: float | None
    median_b: float | None
    p10_p90_a: tuple[float, float] | None
    p10_p90_b: tuple[float, float] | None
    wasserstein: float | None


@dataclass
class Evaluation:
    rate_hz: float
    rows: list[Row]
    values_a: dict[str, np.ndarray] = field(repr=False)
    values_b: dict[str, np.ndarray] = field(repr=False)
    notes: list[str] = field(default_factory=list)

    def row(self, name: str) -> Row:
        return next(r for r in self.rows if r.name == name)

    def as_dict(self) -> dict:
        fa = follow_over_distance(self.values_a["follow"], self.values_a["follow_iid"])
        fb = follow_over_distance(self.values_b["follow"], self.values_b["follow_iid"])

        def clean(a: np.ndarray) -> list:
            return [None if not np.isfinite(v) else float(v) for v in a]

        return {
            "rate_hz": self.rate_hz,
            "quantities": [r.__dict__ | {"p10_p90_a": _pair(r.p10_p90_a), "p10_p90_b": _pair(r.p10_p90_b)}
                           for r in self.rows],
            "follow_over_distance": {"bins_cm": IID_BINS_CM.tolist(), "mean_a_cm_s": clean(fa),
                                     "mean_b_cm_s": clean(fb)},
            "notes": self.notes,
        }


def _pair(p):
    return None if p is None else [p[0], p[1]]


def _stats(v: np.ndarray):
    if v.size == 0:
        return None, None
    p10, med, p90 = np.percentile(v, [10, 50, 90])
    return float(med), (float(p10), float(p90))


def evaluate(tracks_a: list[Track], tracks_b: list[Track], rate_hz: float | None = None,
             default_size_cm: tuple[float, float] = (100.0, 100.0)) -> Evaluation:
    """Distributions of both sets at one rate and the Wasserstein distance of each pair."""
    if not tracks_a or not tracks_b:
        raise ValueError("evaluate needs at least one track in each set")
    rates = sorted({t.frequency_hz for t in tracks_a + tracks_b})
    rate = float(rate_hz) if rate_hz else rates[0]
    notes = []
    if len(rates) > 1 or (rate_hz and rates != [rate]):
        notes.append(f"rates {', '.join(f'{r:g}' for r in rates)} Hz: resampled to {rate:g} Hz "
                     "(linear interpolation)")
    va = set_values(tracks_a, rate, default_size_cm)
    vb = set_values(tracks_b, rate, default_size_cm)
    rows = []
    for name, unit, title in QUANTITIES:
        a, b = va[name], vb[name]
        ma, qa = _stats(a)
        mb, qb = _stats(b)
        w = float(wasserstein_distance(a, b)) if a.size and b.size else None
        rows.append(Row(name, unit, title, int(a.size), int(b.size), ma, mb, qa, qb, w))
    return Evaluation(rate, rows, va, vb, notes)


def format_table(ev: Evaluation, names: tuple[str, str] = ("A", "B")) -> str:
    def num(v):
        return "-" if v is None else f"{v:.2f}"

    def rng(p):
        return "-" if p is None else f"{p[0]:.1f}..{p[1]:.1f}"

    a, b = names
    head = ["quantity", "unit", f"N {a}", f"N {b}", f"median {a}", f"median {b}", f"p10..p90 {a}",
            f"p10..p90 {b}", "Wasserstein"]
    rows = [[r.name, r.unit, str(r.n_a), str(r.n_b), num(r.median_a), num(r.median_b), rng(r.p10_p90_a),
             rng(r.p10_p90_b), num(r.wasserstein)] for r in ev.rows]
    widths = [max(len(x[i]) for x in [head] + rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(x, widths)))
             for x in [head] + rows]
    lines.append(f"(per-step quantities at {ev.rate_hz:g} Hz; Wasserstein distance in the quantity's unit)")
    lines += ev.notes
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------- plots
def write_plots(ev: Evaluation, folder: str | Path, names: tuple[str, str] = ("A", "B")) -> list[Path]:
    """One PNG per quantity (both sets' histograms, W in the title), the positions as two heat maps and
    follow over distance; returns the written paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for r in ev.rows:
        a, b = ev.values_a[r.name], ev.values_b[r.name]
        fig, ax = plt.subplots(figsize=(5, 3.5))
        both = np.concatenate([a, b])
        if both.size:
            lo, hi = np.percentile(both, [0.5, 99.5])
            if hi <= lo:
                lo, hi = lo - 1, hi + 1
            bins = np.linspace(lo, hi, 60)
            for v, label in ((a, names[0]), (b, names[1])):
                if v.size:
                    ax.hist(v, bins=bins, density=True, histtype="step", linewidth=1.5, label=f"{label} (N={v.size})")
            ax.legend(fontsize=8)
        w = "-" if r.wasserstein is None else f"{r.wasserstein:.3g} {r.unit}"
        ax.set_title(f"{r.title}\nWasserstein {w}", fontsize=9)
        ax.set_xlabel(f"{r.name} ({r.unit})")
        ax.set_ylabel("density")
        fig.tight_layout()
        path = out / f"{r.name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)

    fig, axes = plt.subplots(1, 2, figsize=(8, 4))
    edges = np.linspace(-50, 50, 41)
    for ax, v, label in ((axes[0], ev.values_a, names[0]), (axes[1], ev.values_b, names[1])):
        m = min(len(v["position_x"]), len(v["position_y"]))
        h, _, _ = np.histogram2d(v["position_x"][:m], v["position_y"][:m], bins=[edges, edges])
        # log scale: a fish resting in one spot would otherwise hide the rest of the map
        ax.imshow(np.log10(1.0 + h.T), origin="lower", extent=(-50, 50, -50, 50), cmap="viridis")
        ax.set_title(f"position in the tank: {label} (log10 of 1 + count)", fontsize=9)
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
    fig.tight_layout()
    path = out / "position_map.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    written.append(path)

    fig, ax = plt.subplots(figsize=(5, 3.5))
    centres = (IID_BINS_CM[:-1] + IID_BINS_CM[1:]) / 2
    for v, label in ((ev.values_a, names[0]), (ev.values_b, names[1])):
        ax.plot(centres, follow_over_distance(v["follow"], v["follow_iid"]), marker=".", label=label)
    ax.axhline(0, color="grey", linewidth=0.5)
    ax.set_xlabel("distance between individuals (cm)")
    ax.set_ylabel("mean follow (cm/s)")
    ax.set_title("follow over distance", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "follow_over_distance.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    written.append(path)
    return written
