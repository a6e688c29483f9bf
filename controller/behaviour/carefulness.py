"""docs/method.md §4: the carefulness policies of the four modes, one small class each behind one protocol.

The machine (behaviour/machine.py) calls, per trial:

    policy.reset()                          # start of a trial
    policy.begin_approach(t_s)              # each approach phase starts (random corrects chi, then draws its bin)
    a = policy.update(avoidance)            # every trial step whose scores advanced (competent, inverse)
    policy.end_approach(t_s)                # each approach phase ends (random with "approach" corrects chi here)
    policy.value                            # the carefulness to use / report now

Outside approach: competent and inverse keep integrating (their score runs all trial long); fixed and
random report the value they use in approach (random: the last one drawn).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

import numpy as np

from controller.config import CarefulnessConfig
from controller.metrics import carefulness_step, carefulness_update_function
from controller.modes import MODES, Mode
from controller.rules import layout, rule


N_BINS = 10


@layout
class CarefulnessParams(NamedTuple):
    """docs/method.md §4's parameters of one mode, as the policies and the compiled engine take them (its
    TrialParams has these fields): the initial carefulness, eta, the baseline b_e, the form (1.0: printed,
    0.0: integrator), the sign (-1.0 for inverse, else 1.0), fixed's value and random's correction span (1.0:
    'held', the time from one draw to the next; 0.0: 'approach', the approach phase)."""

    care_initial: float
    care_eta: float
    care_base: float
    care_printed: float
    care_sign: float
    fixed_value: float
    random_held: float


def carefulness_params(cfg: CarefulnessConfig, mode: str) -> CarefulnessParams:
    """The configuration's ``[carefulness]`` for ``mode`` as CarefulnessParams (an unknown form: ValueError)."""
    carefulness_update_function(cfg.form)  # rejects an unknown form
    return CarefulnessParams(float(cfg.initial), float(cfg.eta), float(cfg.baseline),
                             1.0 if cfg.form == "printed" else 0.0, -1.0 if mode == Mode.INVERSE else 1.0,
                             float(cfg.fixed_value), 1.0 if cfg.random_correction == "held" else 0.0)


class CarefulnessPolicy(Protocol):
    mode: str
    value: float

    def reset(self) -> None: ...

    def begin_approach(self, t_s: float) -> None: ...

    def end_approach(self, t_s: float) -> None: ...

    def update(self, avoidance: float) -> float: ...


class AdaptiveCarefulness:
    """docs/method.md §4 competent (sign +1) and inverse (sign -1): a_t integrates (E_t - 0.5) every trial step.

    ``cfg.form`` chooses the binding integrator form or the paper's printed form (which collapses). This
    object is the one place that holds the carefulness parameters (eta, baseline, sign) of a running trial.
    """

    __slots__ = ("mode", "value", "_initial", "_eta", "_base", "_dt", "_sign", "_printed")

    def __init__(self, cfg: CarefulnessConfig, dt_s: float, *, inverse: bool = False):
        self.mode = Mode.INVERSE if inverse else Mode.COMPETENT
        p = carefulness_params(cfg, self.mode)
        self._initial = p.care_initial
        self._eta = p.care_eta
        self._base = p.care_base
        self._dt = float(dt_s)
        self._sign = p.care_sign
        self._printed = p.care_printed != 0.0
        self.value = self._initial

    def reset(self) -> None:
        self.value = self._initial

    def begin_approach(self, t_s: float) -> None:
        pass

    def end_approach(self, t_s: float) -> None:
        pass

    def update(self, avoidance: float) -> float:
        """docs/method.md §4: a_t from a_{t-1} and the avoidance score E_t (controller.metrics.carefulness_step,
        the rule the compiled engine runs too)."""
        self.value = a = carefulness_step(self.value, avoidance, self._eta, self._base, self._dt, self._sign,
                                          self._printed)
        return a


class FixedCarefulness:
    """docs/method.md §4 fixed: a = 0.528 (cfg.fixed_value) in every approach phase."""

    __slots__ = ("mode", "value")

    def __init__(self, cfg: CarefulnessConfig):
        self.mode = Mode.FIXED
        self.value = carefulness_params(cfg, Mode.FIXED).fixed_value

    def reset(self) -> None:
        pass

    def begin_approach(self, t_s: float) -> None:
        pass

    def end_approach(self, t_s: float) -> None:
        pass

    def update(self, avoidance: float) -> float:
        return self.value


@rule
def bin_centre(k: int, n_bins: int) -> float:
    """docs/method.md §4: the centre of bin k of n_bins ([0, .1], (.1, .2], ..., (.9, 1] for 10)."""
    return (k + 0.5) / n_bins


def bin_centres(n_bins: int = N_BINS) -> tuple[float, ...]:
    """docs/method.md §4: the centres of the bins [0, .1], (.1, .2], ..., (.9, 1]: 0.05, 0.15, ..., 0.95."""
    return tuple(bin_centre(k, n_bins) for k in range(n_bins))


def carefulness_bin(a: float, n_bins: int = N_BINS) -> int:
    """docs/method.md §4 table: bin index of a carefulness value; bin 0 is [0, .1], bin k>0 is (k/10, (k+1)/10]."""
    k = math.ceil(a * n_bins) - 1
    return min(max(k, 0), n_bins - 1)


@rule
def draw_bin(weights, u: float) -> int:
    """The bin k whose cumulative normalised weight first exceeds u in [0, 1) (inverse-CDF draw)."""
    total = 0.0
    for w in weights:
        total += w
    target = u * total
    acc = 0.0
    last = 0
    for k, w in enumerate(weights):
        if w > 0.0:
            last = k
            acc += w
            if target < acc:
                return k
    return last  # rounding at u close to 1


@rule
def any_positive(weights) -> bool:
    for w in weights:
        if w > 0.0:
            return True
    return False


@rule
def reset_chi(chi, reference) -> None:
    """chi back to the reference distribution, in place. Written as a loop: numba (the compiled engine)
    types ``chi[:] = reference`` in an inlined function as a literal-slice store it cannot always lower
    (seen once in CI: "No definition for lowering static_setitem(array, slice<a:b>, array)")."""
    for k in range(len(chi)):
        chi[k] = reference[k]


@rule
def draw_approach_bin(chi, reference, u: float) -> int:
    """docs/method.md §4 random, an approach begins: chi back to the reference when it is all zero, then the
    bin drawn from it (``u`` uniform in [0, 1)). ``chi`` is changed in place."""
    if not any_positive(chi):
        reset_chi(chi, reference)
    return draw_bin(chi, u)


@rule
def correct_chi(chi, reference, k: int, duration_s: float, trial_duration_s: float) -> None:
    """docs/method.md §4 random, an approach that used bin k ends after ``duration_s``:
    chi_k <- max(0, chi_k - T / trial_duration), chi back to the reference when it is all zero (in place)."""
    chi[k] = max(0.0, chi[k] - duration_s / trial_duration_s)
    if not any_positive(chi):
        reset_chi(chi, reference)


@rule
def close_random_span(chi, reference, k: int, span_s: float, trial_duration_s: float, held: bool,
                      at_draw: bool) -> bool:
    """docs/method.md §4 random, when chi is corrected and by how long: ``at_draw`` False at the end of an
    approach phase, True just before the next draw; ``span_s`` the time since bin k was drawn. With
    ``held`` False ('approach') the correction comes at the approach's end, by its length; with ``held`` True
    ('held') before the next draw, by the time the robot held bin k's carefulness (the approach and the lead
    after it). Corrects chi (correct_chi) and returns True when this call closes the span; else leaves chi
    alone and returns False (no bin in use, k < 0, or the other moment)."""
    if k < 0 or held != at_draw:
        return False
    correct_chi(chi, reference, k, span_s, trial_duration_s)
    return True


class RandomCarefulness:
    """docs/method.md §4 random: each approach phase uses the centre of a bin drawn from chi (normalised).

    chi starts as the reference distribution. Just before each new draw, the bin k drawn last is corrected by the
    time T it was held (its approach and the lead after it): chi_k <- max(0, chi_k - T / trial_duration)
    (``[carefulness] random_correction = "held"``, the default; with "approach", T is the approach phase's
    length, subtracted when the phase ends; close_random_span). When chi is all zero it is reset to the reference.
    """

    __slots__ = ("mode", "value", "chi", "bin", "draws", "_reference", "_centres", "_trial_s", "_rng", "_t0",
                 "_initial", "_held")

    def __init__(self, cfg: CarefulnessConfig, rng: np.random.Generator, trial_duration_s: float):
        self.mode = Mode.RANDOM
        self._reference = tuple(float(w) for w in cfg.reference_distribution)
        self._centres = bin_centres(len(self._reference))
        self._trial_s = float(trial_duration_s)
        self._rng = rng
        p = carefulness_params(cfg, Mode.RANDOM)
        self._initial = p.care_initial
        self._held = p.random_held != 0.0
        self.draws: list[int] = []  # bins drawn, in order (for the record and the tests)
        self.reset()

    @property
    def rng(self) -> np.random.Generator:
        """The Generator the bins are drawn from (the compiled engine draws from it too)."""
        return self._rng

    def reset(self) -> None:
        """chi back to the reference distribution; no bin in use."""
        self.chi = list(self._reference)
        self.bin: int | None = None
        self.value = self._initial
        self._t0: float | None = None

    def begin_approach(self, t_s: float) -> None:
        if self.bin is not None and self._t0 is not None:
            if close_random_span(self.chi, self._reference, self.bin, t_s - self._t0, self._trial_s, self._held,
                                 True):
                self._t0 = None
        k = draw_approach_bin(self.chi, self._reference, float(self._rng.random()))
        self.bin = k
        self.draws.append(k)
        self.value = self._centres[k]
        self._t0 = t_s

    def end_approach(self, t_s: float) -> None:
        if self.bin is None or self._t0 is None:
            return
        if close_random_span(self.chi, self._reference, self.bin, t_s - self._t0, self._trial_s, self._held, False):
            self._t0 = None

    def update(self, avoidance: float) -> float:
        return self.value




def make_policy(mode: str, cfg: CarefulnessConfig, dt_s: float, rng: np.random.Generator,
                trial_duration_s: float) -> CarefulnessPolicy:
    """The carefulness policy of one of MODES."""
    if mode == Mode.COMPETENT:
        return AdaptiveCarefulness(cfg, dt_s)
    if mode == Mode.INVERSE:
        return AdaptiveCarefulness(cfg, dt_s, inverse=True)
    if mode == Mode.FIXED:
        return FixedCarefulness(cfg)
    if mode == Mode.RANDOM:
        return RandomCarefulness(cfg, rng, trial_duration_s)
    raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
