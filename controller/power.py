"""Power analysis of an in-silico study (docs/method.md §8, §9): how many fish does a lab need?

A pool of simulated trials is run once per treatment (competent and the control mode, every fish a
new seed of the population). For each study size N (fish, split between the treatments as the
alternation splits them: ceil(N/2) competent, floor(N/2) control), ``replicates`` studies are drawn from
the pools (fish drawn with replacement) and each measure is tested with the two-sided Mann-Whitney U
(docs/method.md §8). The power for N is the share of replicate studies that find the paper's difference:
P < alpha with the medians in the paper's direction (docs/method.md §9). Each power comes with a 95 %
Wilson interval (the replicates are Bernoulli trials); ``n_for_80`` is the smallest N of the list with
power of at least 0.8 (None if none).
"""

from __future__ import annotations

from controller.modes import Mode
import math
from collections.abc import Sequence

import numpy as np

# the measures (summary keys) and the direction of the paper's difference, competent vs control:
# +1 competent higher, -1 competent lower (docs/method.md §9). The paper has no experiment with the
# inverse mode; its measures take experiment 1's directions (the hypothesis the paper tests).
MEASURES = ("follow_mean_s", "approach_count", "avoidance_mean")
PAPER_DIRECTION = {
    "fixed": {"follow_mean_s": 1, "approach_count": -1, "avoidance_mean": -1},
    "random": {"follow_mean_s": 1, "approach_count": -1, "avoidance_mean": 1},
    "inverse": {"follow_mean_s": 1, "approach_count": -1, "avoidance_mean": -1},
}
TARGET_POWER = 0.8


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion (successes of n)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def split_fish(n: int) -> tuple[int, int]:
    """(competent, control) fish of a study of n fish with alternating modes, competent first."""
    return (n + 1) // 2, n // 2


def _values(summaries: Sequence[dict], key: str) -> np.ndarray:
    a = np.asarray([s.get(key) for s in summaries if s.get(key) is not None], dtype=np.float64)
    return a[np.isfinite(a)]


def detected(x1: np.ndarray, x2: np.ndarray, direction: int, alpha: float) -> np.ndarray:
    """Per replicate (rows of x1 and x2): two-sided Mann-Whitney P < alpha and the medians' difference
    in ``direction`` (+1: group 1 higher)."""
    from scipy import stats as sps

    res = sps.mannwhitneyu(x1, x2, alternative="two-sided", axis=1)
    p = np.nan_to_num(np.asarray(res.pvalue, dtype=np.float64), nan=1.0)
    diff = np.median(x1, axis=1) - np.median(x2, axis=1)
    return (p < alpha) & (np.sign(diff) == direction)


def power_curve(competent: Sequence[dict], control: Sequence[dict], control_mode: str, ns: Sequence[int], *,
                replicates: int = 500, alpha: float = 0.05, seed: int = 0,
                measures: Sequence[str] = MEASURES) -> dict:
    """Power for each N of ``ns`` and each measure from replicate studies drawn from the two pools.

    Returns {"control", "n", "replicates", "alpha", "pool": {"competent": N, control: N},
    "power": {measure: [..]}, "ci95": {measure: [[lo, hi], ..]}, "n_for_80": {measure: n | None},
    "direction": {measure: +1 | -1}}."""
    # a plug-in leader (docs/leaders.md) is tested like the inverse mode: in experiment 1's directions
    directions = PAPER_DIRECTION.get(control_mode, PAPER_DIRECTION[Mode.FIXED])
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x504F574552]))  # resampling, apart from the fish
    out = {"control": control_mode, "n": [int(n) for n in ns], "replicates": int(replicates), "alpha": alpha,
           "pool": {"competent": len(competent), control_mode: len(control)},
           "power": {}, "ci95": {}, "n_for_80": {}, "direction": {m: directions[m] for m in measures}}
    for m in measures:
        a, b = _values(competent, m), _values(control, m)
        powers, cis = [], []
        for n in ns:
            n1, n2 = split_fish(int(n))
            if a.size == 0 or b.size == 0:
                powers.append(0.0)
                cis.append([0.0, 1.0])
                continue
            x1 = a[rng.integers(0, a.size, size=(replicates, n1))]
            x2 = b[rng.integers(0, b.size, size=(replicates, n2))]
            k = int(detected(x1, x2, directions[m], alpha).sum())
            powers.append(round(k / replicates, 6))
            lo, hi = wilson_interval(k, replicates)
            cis.append([round(lo, 6), round(hi, 6)])
        out["power"][m] = powers
        out["ci95"][m] = cis
        out["n_for_80"][m] = next((int(n) for n, p in zip(ns, powers) if p >= TARGET_POWER), None)
    return out


def plot_power(result: dict, path: str) -> None:
    """Power over N per measure with the 95 % intervals, and the 80 % line (PNG, or any matplotlib format)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {"follow_mean_s": "mean follow episode", "approach_count": "approaches per trial",
              "avoidance_mean": "avoidance score"}
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ns = result["n"]
    for m, powers in result["power"].items():
        ci = np.asarray(result["ci95"][m])
        yerr = np.vstack([np.asarray(powers) - ci[:, 0], ci[:, 1] - np.asarray(powers)])
        ax.errorbar(ns, powers, yerr=yerr, marker="o", capsize=3, label=labels.get(m, m))
    ax.axhline(TARGET_POWER, color="grey", linestyle="--", linewidth=1, label="80 % power")
    ax.set_xlabel("fish in the study (N, both treatments)")
    ax.set_ylabel(f"power (P < {result['alpha']:g}, paper's direction)")
    ax.set_ylim(-0.02, 1.02)
    pool = result["pool"]
    ax.set_title(f"competent vs {result['control']}: {result['replicates']} replicate studies per N\n"
                 f"(pools of {pool['competent']} / {pool[result['control']]} simulated trials; 95 % Wilson intervals)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
