"""Statistics between treatments (docs/method.md §8), as the paper reports them.

- :func:`mann_whitney`: two-sided Mann-Whitney U with U, P, median [min max] of each group, N1/N2 and the
  common-language effect size CLES = P(X1 > X2) + 0.5 P(X1 = X2), counted over all pairs.
- :func:`t_per_approach_index`: Student's t (equal variances) between treatments for each approach index
  (the follow time after the k-th approach of a trial, ``follow_by_approach_s`` of the summary).
- :func:`unpaired_t`: unpaired Student's t-test, e.g. for the body sizes of the two groups.
- :func:`format_mann_whitney`, :func:`format_t`: the one-line texts the paper prints.

U is scipy's statistic for the first group, U1 = #(x1 > x2) + 0.5 #(x1 = x2), so CLES = U1 / (N1 N2);
U2 = N1 N2 - U1 is given too (the paper quotes either one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _clean(x: Sequence[float | None]) -> np.ndarray:
    a = np.asarray([v for v in x if v is not None], dtype=np.float64)
    return a[np.isfinite(a)]


def cles(x1: Sequence[float], x2: Sequence[float]) -> float:
    """P(X1 > X2) + 0.5 P(X1 = X2) over all N1 * N2 pairs (docs/method.md §8)."""
    a, b = _clean(x1), _clean(x2)
    if a.size == 0 or b.size == 0:
        raise ValueError("CLES needs two non-empty groups")
    diff = np.subtract.outer(a, b)
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def median_range(x: Sequence[float]) -> tuple[float, float, float] | None:
    """(median, min, max), or None for an empty group."""
    a = _clean(x)
    if a.size == 0:
        return None
    return float(np.median(a)), float(a.min()), float(a.max())


def mann_whitney(x1: Sequence[float], x2: Sequence[float]) -> dict:
    """Two-sided Mann-Whitney U test between two treatments (docs/method.md §8). None values are left out."""
    a, b = _clean(x1), _clean(x2)
    if a.size == 0 or b.size == 0:
        raise ValueError(f"Mann-Whitney U needs two non-empty groups (got N1={a.size}, N2={b.size})")
    from scipy import stats as sps  # local: scipy.stats costs ~0.5 s to import, commands load this module

    res = sps.mannwhitneyu(a, b, alternative="two-sided")
    u1 = float(res.statistic)
    return {
        "U": u1,
        "U2": float(a.size * b.size - u1),
        "P": float(res.pvalue),
        "N1": int(a.size),
        "N2": int(b.size),
        "median_range_1": median_range(a),
        "median_range_2": median_range(b),
        "CLES": cles(a, b),
    }


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def format_p(p: float) -> str:
    """The paper's style: 'P=.016', 'P=.0028', 'P<.001'."""
    return _p(p)


def _p(p: float) -> str:
    if p < 0.001:
        return "P<.001"
    return "P=" + f"{p:.2g}".lstrip("0") if p < 1 else "P=1"


def format_mann_whitney(r: dict, names: tuple[str, str] = ("1", "2")) -> str:
    """The paper's style: 'a: 7 [1 36], b: 26 [4 39], N1/N2=23/23, U=124, P=.016, CLES=.71'."""
    parts = []
    for name, key in zip(names, ("median_range_1", "median_range_2")):
        m, lo, hi = r[key]
        parts.append(f"{name}: {_fmt(m)} [{_fmt(lo)} {_fmt(hi)}]")
    cl = "1" if r["CLES"] >= 1 else "0" if r["CLES"] <= 0 else f"{r['CLES']:.2f}".lstrip("0")
    return ", ".join(parts) + f", N1/N2={r['N1']}/{r['N2']}, U={r['U']:g}, {_p(r['P'])}, CLES={cl}"


def unpaired_t(x1: Sequence[float], x2: Sequence[float]) -> dict:
    """Unpaired Student's t-test (equal variances), e.g. body sizes of the two treatment groups."""
    a, b = _clean(x1), _clean(x2)
    if a.size < 2 or b.size < 2:
        raise ValueError(f"a t-test needs at least 2 values per group (got N1={a.size}, N2={b.size})")
    from scipy import stats as sps

    with np.errstate(invalid="ignore", divide="ignore"):
        import warnings

        with warnings.catch_warnings():  # all-equal groups: scipy warns and gives NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            res = sps.ttest_ind(a, b, equal_var=True)
    t, p = float(res.statistic), float(res.pvalue)
    out = {"t": t, "P": p, "df": int(a.size + b.size - 2), "N1": int(a.size), "N2": int(b.size),
           "mean_1": float(a.mean()), "mean_2": float(b.mean()),
           "sd_1": float(a.std(ddof=1)), "sd_2": float(b.std(ddof=1))}
    if not (math.isfinite(t) and math.isfinite(p)):  # no variance in either group: t is undefined
        out.update(t=None, P=None, note="no variance in either group: t is undefined")
    return out


def format_t(r: dict, names: tuple[str, str] | None = None) -> str:
    """The paper's style for a t-test, 't_44 = 0.83, P = .41' (|t|; the sign is in ``r['t']``)."""
    df = r.get("df", r["N1"] + r["N2"] - 2)
    if r["t"] is None:
        return f"t_{df} undefined ({r.get('note', 'too few values')})"
    return f"t_{df} = {abs(r['t']):.2f}, {_p(r['P']).replace('=', ' = ').replace('<', ' < ')}"


def t_per_approach_index(per_trial_1: Sequence[Sequence[float]], per_trial_2: Sequence[Sequence[float]],
                         max_index: int | None = None) -> list[dict]:
    """Student's t between treatments for each approach index k = 1, 2, ...

    ``per_trial_*`` hold one list per trial (e.g. the summary's ``follow_by_approach_s``); a trial
    contributes to index k if it had at least k approaches. Indices where a group has fewer than 2
    values get t and P None.
    """
    n = max([len(v) for v in list(per_trial_1) + list(per_trial_2)], default=0)
    if max_index is not None:
        n = min(n, max_index)
    out = []
    for k in range(n):
        a = [v[k] for v in per_trial_1 if len(v) > k]
        b = [v[k] for v in per_trial_2 if len(v) > k]
        row = {"index": k + 1, "N1": len(a), "N2": len(b),
               "mean_1": float(np.mean(a)) if a else None, "mean_2": float(np.mean(b)) if b else None,
               "t": None, "P": None}
        if len(a) >= 2 and len(b) >= 2:
            r = unpaired_t(a, b)
            if r["t"] is not None:
                row["t"], row["P"] = r["t"], r["P"]
        out.append(row)
    return out


# summary keys compared between treatments, as in the paper
TREATMENT_KEYS = ("follow_mean_s", "follow_total_s", "approach_count", "approaches_before_follow",
                  "avoidance_mean", "carefulness_mean", "robot_speed_approach_mean",
                  "fish_speed_approach_mean", "approach_duration_mean_s")


def compare_treatments(summaries_1: Sequence[dict], summaries_2: Sequence[dict],
                       keys: Sequence[str] = TREATMENT_KEYS) -> dict[str, dict | None]:
    """Mann-Whitney U for each summary key (None where a group has no values)."""
    out: dict[str, dict | None] = {}
    for key in keys:
        a = [s.get(key) for s in summaries_1]
        b = [s.get(key) for s in summaries_2]
        try:
            out[key] = mann_whitney(a, b)
        except ValueError:
            out[key] = None
    return out
