"""docs/method.md §3-4 as small pure functions: approach speed, avoidance and follow scores, carefulness.

Two ways to use them, with identical results (``==``, not ``isclose``):

* step by step inside the 25 Hz loop: :class:`ScoreState` for the scores (plain floats and ``math``,
  through the rule :func:`score_step`); the carefulness policy (``AdaptiveCarefulness.update`` in
  controller/behaviour/carefulness.py) through the rule :func:`carefulness_step`. The compiled engine
  (controller.sim.engine) runs the same two rules, compiled (controller.rules);
* over whole arrays offline (a track file): :func:`score_arrays` and :func:`carefulness_arrays`.

The formulas are the scalar functions below; :func:`score_step` chains them. :func:`score_arrays` carries
vectorised copies of :func:`approach_speed_cm_s`, :func:`avoidance_event` / :func:`follow_event`,
:func:`avoidance_update` and :func:`follow_update`, with the same IEEE operations in the same order (+, -,
*, / and sqrt are correctly rounded in numpy and in plain Python), so the results are equal, not close.
:func:`carefulness_arrays` calls :func:`carefulness_integrator` or :func:`carefulness_printed`.
tests/controller/test_metrics.py asserts the equality of the step-wise with the array-wise values.

Lost samples (NaN positions): d_t, e_t, o_t are NaN and the scores (and carefulness) are held. The first
valid sample after a lost one only stores positions (d_t needs two consecutive valid samples), like the
very first sample of a trial.

Units: positions in cm, d_t in cm/s, dt in s. Frame: docs/method.md §1 (y up), but nothing here depends on it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from controller.config import CarefulnessConfig, MetricsConfig
from controller.rules import layout, rule


NAN = float("nan")

__all__ = [
    "approach_speed_cm_s",
    "clip_normalise",
    "clip01",
    "avoidance_event",
    "follow_event",
    "in_interaction_zone",
    "avoidance_update",
    "follow_update",
    "carefulness_integrator",
    "carefulness_printed",
    "carefulness_update_function",
    "ScoreParams",
    "ScoreState",
    "score_params",
    "score_arrays",
    "carefulness_arrays",
]


# ---------------------------------------------------------------------------------------------- docs/method.md §3
@rule
def approach_speed_cm_s(
    fx_prev: float, fy_prev: float, fx: float, fy: float, rx_prev: float, ry_prev: float, dt_s: float
) -> float:
    """docs/method.md §3: d_t = (phi_t . rho_t) / |rho_t| / dt, in cm/s (positive: the fish moves towards the robot).

    phi_t = f_t - f_{t-1} (fish motion), rho_t = r_{t-1} - f_{t-1} (fish to robot, previous step).
    The /dt is docs/method.md §3's fix of the paper: its clip bounds 2.5 and 10 are speeds. 0.0 when |rho_t| == 0.
    """
    rho_x = rx_prev - fx_prev
    rho_y = ry_prev - fy_prev
    norm = math.sqrt(rho_x * rho_x + rho_y * rho_y)
    if norm == 0.0:
        return 0.0
    return ((fx - fx_prev) * rho_x + (fy - fy_prev) * rho_y) / norm / dt_s


@rule
def clip_normalise(x: float, lo: float, hi: float) -> float:
    """docs/method.md §3: |x|_lo^hi = (clip(x, lo, hi) - lo) / (hi - lo), in [0, 1].
    (The clip written out: min(max(x, lo), hi) to the bit, NaN kept, several times faster in CPython.)"""
    c = lo if x < lo else x
    c = hi if c > hi else c
    return (c - lo) / (hi - lo)


@rule
def clip01(x: float) -> float:
    """Clip to [0, 1] (the outer |.|_0^1 of docs/method.md §3 and 4): min(max(x, 0.0), 1.0) written out."""
    c = 0.0 if x < 0.0 else x
    return 1.0 if c > 1.0 else c


@rule
def avoidance_event(d_cm_s: float, lo: float, hi: float) -> float:
    """docs/method.md §3: e_t = |-d_t|_{v_s}^{v_p} if d_t < 0 else 0 (moving away from the robot)."""
    return clip_normalise(-d_cm_s, lo, hi) if d_cm_s < 0.0 else 0.0


@rule
def follow_event(d_cm_s: float, lo: float, hi: float) -> float:
    """docs/method.md §3: o_t = |d_t|_{v_s}^{v_p} if d_t > 0 else 0 (moving towards the robot)."""
    return clip_normalise(d_cm_s, lo, hi) if d_cm_s > 0.0 else 0.0


@rule
def in_interaction_zone(fx: float, fy: float, rx: float, ry: float, zone_cm: float) -> bool:
    """docs/method.md §3: I_t = 1 if |f_t - r_t| < d_I (56 cm), current positions."""
    dx = fx - rx
    dy = fy - ry
    return math.sqrt(dx * dx + dy * dy) < zone_cm


@rule
def avoidance_update(score_prev: float, e: float, in_zone: bool, beta: float, scale: float) -> float:
    """docs/method.md §3: E_t = clip(beta * I_t * s_e * e_t + (1 - beta) * E_{t-1}, 0, 1)."""
    i = 1.0 if in_zone else 0.0
    return clip01(beta * i * scale * e + (1.0 - beta) * score_prev)


@rule
def follow_update(score_prev: float, o: float, in_zone: bool, beta: float, scale: float, decay: float) -> float:
    """docs/method.md §3: O_t = clip(beta_o * I_t * s_o * (1 + exp(-o_t / 3)) * o_t + (1 - beta_o) * O_{t-1}, 0, 1)."""
    i = 1.0 if in_zone else 0.0
    return clip01(beta * i * scale * (1.0 + math.exp(-o / decay)) * o + (1.0 - beta) * score_prev)


# ---------------------------------------------------------------------------------------------- docs/method.md §4
@rule
def carefulness_integrator(
    a_prev: float, avoidance: float, eta: float, baseline: float, dt_s: float, sign: float = 1.0
) -> float:
    """docs/method.md §4 (competent, the binding form): a_t = clip(a_{t-1} + eta * sign * (E_t - b_e) * dt, 0, 1).

    sign = +1 competent, -1 inverse (docs/method.md §4: the sign of (E_t - 0.5) flipped).
    """
    return clip01(a_prev + eta * (sign * (avoidance - baseline)) * dt_s)


@rule
def carefulness_printed(
    a_prev: float, avoidance: float, eta: float, baseline: float, dt_s: float, sign: float = 1.0
) -> float:
    """docs/method.md §4, the paper's printed form (option ``form = "printed"``):
    a_t = clip((1 - eta) * a_{t-1} + eta * sign * (E_t - b_e) * dt, 0, 1).

    It decays a towards (E_t - b_e) * dt <= 0.02 within seconds whatever the fish does (docs/method.md §4).
    """
    return clip01((1.0 - eta) * a_prev + eta * (sign * (avoidance - baseline)) * dt_s)


def carefulness_update_function(form: str):
    """The docs/method.md §4 update for ``cfg.carefulness.form`` ("integrator" or "printed")."""
    if form == "integrator":
        return carefulness_integrator
    if form == "printed":
        return carefulness_printed
    raise ValueError(f"carefulness.form must be 'integrator' or 'printed', not {form!r}")


@rule
def score_step(dt_s: float, lo: float, hi: float, beta_e: float, scale_e: float, beta_o: float, scale_o: float,
               decay_o: float, fx_prev: float, fy_prev: float, rx_prev: float, ry_prev: float, fx: float,
               fy: float, in_zone: bool, avoidance: float, follow: float) -> tuple[float, float, float, float, float]:
    """docs/method.md §3, one step of two consecutive valid samples: (d_t, e_t, o_t, E_t, O_t) from the
    previous and current positions and E_{t-1}, O_{t-1} (the formulas above, chained)."""
    d = approach_speed_cm_s(fx_prev, fy_prev, fx, fy, rx_prev, ry_prev, dt_s)
    e = avoidance_event(d, lo, hi)
    o = follow_event(d, lo, hi)
    return (d, e, o, avoidance_update(avoidance, e, in_zone, beta_e, scale_e),
            follow_update(follow, o, in_zone, beta_o, scale_o, decay_o))


@rule
def carefulness_step(a_prev: float, avoidance: float, eta: float, baseline: float, dt_s: float, sign: float,
                     printed: bool) -> float:
    """docs/method.md §4: the carefulness update of the configured form (printed or integrator)."""
    if printed:
        return carefulness_printed(a_prev, avoidance, eta, baseline, dt_s, sign)
    return carefulness_integrator(a_prev, avoidance, eta, baseline, dt_s, sign)


# ---------------------------------------------------------------------------------------------- step-wise
@layout
class ScoreParams(NamedTuple):
    """docs/method.md §3's parameters as ScoreState and the compiled engine take them (its TrialParams has
    these fields): the clip bounds of d_t (cm/s), the interaction zone d_I (cm), beta, scale (and decay) of
    the avoidance and follow scores, and their initial values E_0, O_0."""

    sc_lo: float
    sc_hi: float
    sc_zone: float
    sc_beta_e: float
    sc_scale_e: float
    sc_beta_o: float
    sc_scale_o: float
    sc_decay_o: float
    sc_e0: float
    sc_o0: float


def score_params(cfg: MetricsConfig) -> ScoreParams:
    """The configuration's ``[metrics]`` as ScoreParams (floats)."""
    return ScoreParams(float(cfg.clip_low_cm_s), float(cfg.clip_high_cm_s), float(cfg.interaction_zone_cm),
                       float(cfg.avoidance_beta), float(cfg.avoidance_scale), float(cfg.follow_beta),
                       float(cfg.follow_scale), float(cfg.follow_decay), float(cfg.avoidance_initial),
                       float(cfg.follow_initial))


class ScoreState:
    """docs/method.md §3 step by step: call :meth:`update` once per control step with the current positions (cm).

    The first call (and the first after a lost sample) only stores the positions. NaN in any coordinate,
    or :meth:`mark_lost`, is a lost sample: the scores are held and d_t is NaN.

    Attributes after each update: ``avoidance`` (E_t), ``follow`` (O_t), ``d_cm_s`` (d_t), ``e``, ``o``,
    ``in_zone`` (I_t), ``distance_cm`` (|f_t - r_t|, NaN when lost), ``updated`` (the scores advanced).
    """

    __slots__ = (
        "_dt", "_lo", "_hi", "_zone", "_beta_e", "_scale_e", "_beta_o", "_scale_o", "_decay_o",
        "_e0", "_o0", "_fx", "_fy", "_rx", "_ry", "_primed",
        "avoidance", "follow", "d_cm_s", "e", "o", "in_zone", "distance_cm", "updated",
    )

    def __init__(self, cfg: MetricsConfig, dt_s: float):
        self._dt = float(dt_s)
        (self._lo, self._hi, self._zone, self._beta_e, self._scale_e, self._beta_o, self._scale_o, self._decay_o,
         self._e0, self._o0) = score_params(cfg)
        self.reset()

    def params(self) -> ScoreParams:
        """This state's parameters as one typed record (what the compiled engine takes)."""
        return ScoreParams(self._lo, self._hi, self._zone, self._beta_e, self._scale_e, self._beta_o,
                           self._scale_o, self._decay_o, self._e0, self._o0)

    def reset(self) -> None:
        """Back to E_0, O_0 (docs/method.md §3: at the start of each trial) with no stored positions."""
        self.avoidance = self._e0
        self.follow = self._o0
        self._primed = False
        self._fx = self._fy = self._rx = self._ry = NAN
        self.d_cm_s = self.e = self.o = self.distance_cm = NAN
        self.in_zone = False
        self.updated = False

    def mark_lost(self) -> None:
        """A lost sample: scores held, the next valid sample only stores positions."""
        self._primed = False
        self.d_cm_s = self.e = self.o = self.distance_cm = NAN
        self.in_zone = False
        self.updated = False

    def update(self, fx: float, fy: float, rx: float, ry: float) -> None:
        """One control step with the current fish (fx, fy) and robot (rx, ry) positions in cm."""
        if fx != fx or fy != fy or rx != rx or ry != ry:  # NaN: lost sample
            self.mark_lost()
            return
        dx = fx - rx
        dy = fy - ry
        dist = math.sqrt(dx * dx + dy * dy)
        self.distance_cm = dist
        in_zone = dist < self._zone
        self.in_zone = in_zone
        if self._primed:
            d, e, o, self.avoidance, self.follow = score_step(
                self._dt, self._lo, self._hi, self._beta_e, self._scale_e, self._beta_o, self._scale_o,
                self._decay_o, self._fx, self._fy, self._rx, self._ry, fx, fy, in_zone, self.avoidance,
                self.follow)
            self.d_cm_s = d
            self.e = e
            self.o = o
            self.updated = True
        else:
            self._primed = True
            self.d_cm_s = self.e = self.o = NAN
            self.updated = False
        self._fx = fx
        self._fy = fy
        self._rx = rx
        self._ry = ry


# ---------------------------------------------------------------------------------------------- array-wise
def score_arrays(fish_xy, robot_xy, metrics_cfg: MetricsConfig, dt_s: float) -> dict[str, np.ndarray]:
    """docs/method.md §3 over whole tracks: fish_xy and robot_xy are (T, 2) in cm, NaN rows for lost samples.

    Returns float arrays of length T: "approach_speed_cm_s" (d_t, NaN where it cannot be computed),
    "e", "o" (NaN there too), "in_zone" (bool, False where a position is missing), "avoidance" (E_t),
    "follow" (O_t), and "updated" (bool: the scores advanced at this step). Equal (==) to stepping
    :class:`ScoreState` over the same rows.
    """
    f = np.asarray(fish_xy, dtype=np.float64)
    r = np.asarray(robot_xy, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != 2 or r.shape != f.shape:
        raise ValueError(f"fish_xy and robot_xy must both be (T, 2); got {f.shape} and {r.shape}")
    n = f.shape[0]
    lo = float(metrics_cfg.clip_low_cm_s)
    hi = float(metrics_cfg.clip_high_cm_s)
    zone = float(metrics_cfg.interaction_zone_cm)
    dt = float(dt_s)

    present = ~(np.isnan(f).any(axis=1) | np.isnan(r).any(axis=1))
    valid = np.zeros(n, dtype=bool)  # d_t computable: this and the previous sample present
    valid[1:] = present[1:] & present[:-1]

    fx, fy, rx, ry = f[:, 0], f[:, 1], r[:, 0], r[:, 1]
    dx = fx - rx
    dy = fy - ry
    in_zone = present & (np.sqrt(dx * dx + dy * dy) < zone)

    d = np.full(n, np.nan)
    if n > 1:
        with np.errstate(invalid="ignore", divide="ignore"):
            rho_x = rx[:-1] - fx[:-1]
            rho_y = ry[:-1] - fy[:-1]
            norm = np.sqrt(rho_x * rho_x + rho_y * rho_y)
            dd = ((fx[1:] - fx[:-1]) * rho_x + (fy[1:] - fy[:-1]) * rho_y) / norm / dt
            dd = np.where(norm == 0.0, 0.0, dd)
        d[1:] = np.where(valid[1:], dd, np.nan)

    span = hi - lo
    with np.errstate(invalid="ignore"):
        e = np.where(d < 0.0, (np.minimum(np.maximum(-d, lo), hi) - lo) / span, 0.0)
        o = np.where(d > 0.0, (np.minimum(np.maximum(d, lo), hi) - lo) / span, 0.0)
    e[~valid] = np.nan
    o[~valid] = np.nan

    beta_e, scale_e = float(metrics_cfg.avoidance_beta), float(metrics_cfg.avoidance_scale)
    beta_o, scale_o = float(metrics_cfg.follow_beta), float(metrics_cfg.follow_scale)
    decay_o = float(metrics_cfg.follow_decay)
    a_t = float(metrics_cfg.avoidance_initial)
    o_t = float(metrics_cfg.follow_initial)
    exp = math.exp
    keep_e = 1.0 - beta_e
    keep_o = 1.0 - beta_o
    av_list = []
    fo_list = []
    # avoidance_update / follow_update inlined (same float operations, as in ScoreState.update)
    for ok, et, ot, iz in zip(valid.tolist(), e.tolist(), o.tolist(), in_zone.tolist()):
        if ok:
            i = 1.0 if iz else 0.0
            v = beta_e * i * scale_e * et + keep_e * a_t
            a_t = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
            v = beta_o * i * scale_o * (1.0 + exp(-ot / decay_o)) * ot + keep_o * o_t
            o_t = 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)
        av_list.append(a_t)
        fo_list.append(o_t)
    avoid = np.array(av_list, dtype=np.float64).reshape(n)
    follow = np.array(fo_list, dtype=np.float64).reshape(n)
    return {
        "approach_speed_cm_s": d,
        "e": e,
        "o": o,
        "in_zone": in_zone,
        "avoidance": avoid,
        "follow": follow,
        "updated": valid,
    }


def carefulness_arrays(
    avoidance,
    updated,
    cfg: CarefulnessConfig,
    dt_s: float,
    *,
    inverse: bool = False,
    initial: float | None = None,
) -> np.ndarray:
    """docs/method.md §4 over a whole trial: a_t from the avoidance scores E_t (competent, or inverse), held where
    ``updated`` is False (lost samples). Uses ``cfg.form``; equal (==) to the loop's step-wise values.
    """
    upd = carefulness_update_function(cfg.form)
    eta, base = float(cfg.eta), float(cfg.baseline)
    sign = -1.0 if inverse else 1.0
    a = float(cfg.initial if initial is None else initial)
    dt = float(dt_s)
    av = np.asarray(avoidance, dtype=np.float64)
    ok = np.asarray(updated, dtype=bool)
    out = np.empty(av.shape[0])
    for t, (u, e_t) in enumerate(zip(ok.tolist(), av.tolist())):
        if u:
            a = upd(a, e_t, eta, base, dt, sign)
        out[t] = a
    return out
