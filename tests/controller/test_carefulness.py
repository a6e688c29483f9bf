"""docs/method.md §4: the carefulness policies (competent, fixed, random with its chi correction, inverse)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.behaviour.carefulness import (
    AdaptiveCarefulness,
    FixedCarefulness,
    RandomCarefulness,
    bin_centres,
    carefulness_bin,
    draw_bin,
    make_policy,
)
from controller.config import REFERENCE_CAREFULNESS, CarefulnessConfig
from controller.metrics import carefulness_integrator, carefulness_printed

C = CarefulnessConfig()
DT = 0.04
TRIAL_S = 600.0
REF = np.array(REFERENCE_CAREFULNESS) / sum(REFERENCE_CAREFULNESS)


def tvd(p, q) -> float:
    p = np.asarray(p, float) / np.sum(p)
    q = np.asarray(q, float) / np.sum(q)
    return 0.5 * float(np.abs(p - q).sum())


def test_bin_centres_and_bins():
    assert bin_centres() == pytest.approx((0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95))
    # docs/method.md §4 table: [0, .1] is bin 0, (.1, .2] bin 1, ..., (.9, 1] bin 9
    assert carefulness_bin(0.0) == 0 and carefulness_bin(0.1) == 0
    assert carefulness_bin(0.11) == 1 and carefulness_bin(0.55) == 5
    assert carefulness_bin(0.95) == 9 and carefulness_bin(1.0) == 9


def test_draw_bin_inverse_cdf():
    # weights (2, 0, 8) normalised (.2, 0, .8): u < .2 -> bin 0; the empty bin 1 is never drawn
    assert draw_bin([2.0, 0.0, 8.0], 0.0) == 0
    assert draw_bin([2.0, 0.0, 8.0], 0.19) == 0
    assert draw_bin([2.0, 0.0, 8.0], 0.2) == 2
    assert draw_bin([2.0, 0.0, 8.0], 0.999999) == 2
    assert draw_bin([0.0, 0.0, 1.0], 0.0) == 2


def test_random_chi_correction_and_reset():
    # random_correction "approach": chi_k corrected at the approach's end (the default "held": below)
    pol = RandomCarefulness(CarefulnessConfig(random_correction="approach"), np.random.default_rng(5), TRIAL_S)
    assert pol.chi == list(REFERENCE_CAREFULNESS)
    pol.begin_approach(10.0)
    k = pol.bin
    assert pol.value == pytest.approx((k + 0.5) / 10)  # the bin's centre
    pol.end_approach(40.0)  # T = 30 s: chi_k <- max(0, chi_k - 30 / 600) = chi_k - 0.05
    expected = list(REFERENCE_CAREFULNESS)
    expected[k] = max(0.0, expected[k] - 0.05)
    assert pol.chi == pytest.approx(expected)
    assert pol.value == pytest.approx((k + 0.5) / 10)  # still reported after the phase (lead uses the last)
    # Phases of a whole trial duration zero their bin (every weight < 1). A zeroed bin is never drawn
    # again, so 10 such phases draw 10 distinct bins, then chi is all zero and resets to the reference.
    pol.reset()
    seen = []
    t = 0.0
    for i in range(10):
        pol.begin_approach(t)
        assert pol.bin not in seen
        seen.append(pol.bin)
        t += TRIAL_S
        pol.end_approach(t)
        if i < 9:
            assert sum(w == 0.0 for w in pol.chi) == i + 1
    assert sorted(seen) == list(range(10))
    assert pol.chi == list(REFERENCE_CAREFULNESS)  # reset


def test_random_time_weighted_distribution_matches_reference():
    # Many approach phases of random lengths (0.5-60 s); weight each used value by its phase's length.
    rng = np.random.default_rng(11)
    pol = RandomCarefulness(C, np.random.default_rng(12), TRIAL_S)
    time_in_bin = np.zeros(10)
    t = 0.0
    for trial in range(40):
        pol.reset()
        trial_t = 0.0
        while trial_t < TRIAL_S:
            length = float(rng.uniform(0.5, 60.0))
            pol.begin_approach(t)
            time_in_bin[carefulness_bin(pol.value)] += length
            t += length
            trial_t += length
            pol.end_approach(t)
    d = tvd(time_in_bin, REF)
    assert d < 0.1, d
    # the check can fail: a uniform policy is 0.29 away from the reference
    assert tvd(np.ones(10), REF) > 0.25


def test_random_correction_pulls_short_runs_towards_reference():
    # With the correction, each trial's own time-weighted distribution is closer to the reference than
    # plain sampling from the reference would be (compared over the same random phase lengths).
    rng = np.random.default_rng(1)
    corrected, plain = [], []
    for trial in range(60):
        lengths = rng.uniform(0.5, 60.0, size=200)
        lengths = lengths[np.cumsum(lengths) <= TRIAL_S]
        pol = RandomCarefulness(C, np.random.default_rng(1000 + trial), TRIAL_S)
        h_c = np.zeros(10)
        t = 0.0
        for L in lengths:
            pol.begin_approach(t)
            h_c[pol.bin] += L
            t += L
            pol.end_approach(t)
        draws = np.random.default_rng(2000 + trial).choice(10, size=len(lengths), p=REF)
        h_p = np.bincount(draws, weights=lengths, minlength=10)
        corrected.append(tvd(h_c, REF))
        plain.append(tvd(h_p, REF))
    assert np.mean(corrected) < np.mean(plain)


def test_fixed_policy():
    pol = FixedCarefulness(C)
    assert pol.value == 0.528
    pol.begin_approach(0.0)
    assert pol.update(1.0) == 0.528 and pol.update(0.0) == 0.528
    pol.end_approach(10.0)
    assert pol.value == 0.528


def test_competent_and_inverse_policies():
    comp = AdaptiveCarefulness(C, DT)
    inv = AdaptiveCarefulness(C, DT, inverse=True)
    # E = 0.9: a = 0.5 + 0.075 * 0.4 * 0.04 = 0.5012; inverse 0.4988
    assert comp.update(0.9) == pytest.approx(0.5012)
    assert inv.update(0.9) == pytest.approx(0.4988)
    comp.reset()
    assert comp.value == 0.5


@pytest.mark.parametrize("form, formula", [("integrator", carefulness_integrator), ("printed", carefulness_printed)])
@pytest.mark.parametrize("inverse", [False, True])
def test_adaptive_update_equals_the_formula(form, formula, inverse):
    # AdaptiveCarefulness.update is an inlined copy of the docs/method.md §4 functions: equal, not close,
    # over a long run that also clips at 0 and 1 (a large eta drives it into both walls)
    for eta in (0.075, 40.0):
        cfg = CarefulnessConfig(form=form, eta=eta)
        pol = AdaptiveCarefulness(cfg, DT, inverse=inverse)
        sign = -1.0 if inverse else 1.0
        a = cfg.initial
        seen = set()
        for e in np.random.default_rng(3).random(3000).tolist() + [0.0] * 50 + [1.0] * 50:
            a = formula(a, e, cfg.eta, cfg.baseline, DT, sign)
            assert pol.update(e) == a and pol.value == a
            seen.add(a)
        if eta > 1.0 and form == "integrator":
            assert 0.0 in seen and 1.0 in seen  # the clip ran


def test_adaptive_rejects_an_unknown_form():
    with pytest.raises(ValueError, match="integrator"):
        AdaptiveCarefulness(CarefulnessConfig.model_construct(**{**C.model_dump(), "form": "euler"}), DT)


def test_make_policy_modes_and_bad_mode():
    rng = np.random.default_rng(0)
    assert make_policy("competent", C, DT, rng, TRIAL_S).mode == "competent"
    assert make_policy("inverse", C, DT, rng, TRIAL_S).mode == "inverse"
    assert make_policy("fixed", C, DT, rng, TRIAL_S).mode == "fixed"
    assert make_policy("random", C, DT, rng, TRIAL_S).mode == "random"
    with pytest.raises(ValueError, match="unknown mode"):
        make_policy("shy", C, DT, rng, TRIAL_S)


def test_reference_distribution_from_config():
    # a pre-trial distribution replaces the reference: all mass in bin 2 -> always 0.25
    cfg = CarefulnessConfig(reference_distribution=(0, 0, 1, 0, 0, 0, 0, 0, 0, 0))
    pol = RandomCarefulness(cfg, np.random.default_rng(0), TRIAL_S)
    for i in range(5):
        pol.begin_approach(float(i))
        assert pol.value == pytest.approx(0.25)
        pol.end_approach(float(i) + 700.0)  # zeroes bin 2 -> reset to the reference, bin 2 again


def test_random_draws_and_correction_by_hand_on_the_method_table():
    # docs/method.md §4, worked by hand on the reference table (the weights sum to 1.000000):
    # cumulative .112739 .144349 .178475 .220817 .290535 .370851 .436002 .544999 .671345 1.000000
    from controller.behaviour.carefulness import correct_chi, draw_approach_bin

    ref = list(REFERENCE_CAREFULNESS)
    chi = list(ref)
    # u = 0.5: .436002 <= 0.5 < .544999 -> bin 7, carefulness 0.75 for the whole phase
    k = draw_approach_bin(chi, ref, 0.5)
    assert k == 7 and bin_centres()[k] == pytest.approx(0.75)
    # the phase lasts 60 s of a 600 s trial: chi_7 <- max(0, .108997 - 60 / 600) = .008997
    correct_chi(chi, ref, k, 60.0, 600.0)
    assert chi[7] == pytest.approx(0.008997)
    assert chi[:7] == ref[:7] and chi[8:] == ref[8:]
    # chi now sums to 0.9; u = 0.44 -> 0.396 of it: bin 5 ends at .370851, bin 6 at .436002 -> bin 6
    assert draw_approach_bin(chi, ref, 0.44) == 6
    # u = 0.49 -> 0.441: bin 6 ends at .436002, bin 7 (now .008997) at .444999 -> bin 7, still drawable
    assert draw_approach_bin(chi, ref, 0.49) == 7
    # a 6 s phase in bin 7 empties it: max(0, .008997 - .01) = 0, and it is never drawn again
    correct_chi(chi, ref, 7, 6.0, 600.0)
    assert chi[7] == 0.0
    assert all(draw_approach_bin(chi, ref, u) != 7 for u in np.linspace(0.0, 0.999, 400))
    # bin 9 (.328655) takes 197.2 s to empty: 197 s leaves .000322, so it is still drawn at u close to 1
    correct_chi(chi, ref, 9, 197.0, 600.0)
    assert chi[9] == pytest.approx(0.328655 - 197.0 / 600.0)
    assert draw_approach_bin(chi, ref, 0.9999999) == 9


def test_random_time_share_follows_the_reference_only_when_phases_last_alike():
    # docs/method.md §4: the correction subtracts T / trial_duration. When every phase lasts 10 s the time
    # per bin follows the reference (above); when a careful phase lasts longer (here 5 s + 25 s x a, as
    # the simulated approaches do: a fish that keeps still is circled), the time drifts to the careful
    # bins, because one trial's ~300 s of approaches empties at most half of chi: the rule, not a bug.
    def share(length_of):
        time_in_bin = np.zeros(10)
        for trial in range(60):
            pol = RandomCarefulness(C, np.random.default_rng(100 + trial), TRIAL_S)
            t = 0.0
            while t < 300.0:
                pol.begin_approach(t)
                length = length_of(pol.value)
                time_in_bin[pol.bin] += length
                t += length
                pol.end_approach(t)
        return time_in_bin / time_in_bin.sum()

    centres = np.asarray(bin_centres())
    alike = share(lambda a: 10.0)
    careful_longer = share(lambda a: 5.0 + 25.0 * a)
    assert abs(float(alike @ centres) - float(REF @ centres)) < 0.03  # reference mean 0.653
    assert float(careful_longer @ centres) > float(REF @ centres) + 0.05


def test_random_held_span_by_hand_on_the_method_table():
    # docs/method.md §4, [carefulness] random_correction: "approach" corrects chi_k at the approach's end by
    # its length; "held" before the next draw by the time bin k was held (approach and the lead after it).
    from controller.behaviour.carefulness import close_random_span

    ref = list(REFERENCE_CAREFULNESS)
    # bin 9 (.328655) drawn at 0 s, approach ends at 30 s, the lead after it at 90 s (the next draw).
    chi = list(ref)
    assert not close_random_span(chi, ref, 9, 30.0, 600.0, True, False)  # held: nothing at the approach's end
    assert chi == ref
    assert close_random_span(chi, ref, 9, 90.0, 600.0, True, True)  # held: .328655 - 90 / 600 = .178655
    assert chi[9] == pytest.approx(0.178655) and chi[:9] == ref[:9]
    chi = list(ref)
    assert close_random_span(chi, ref, 9, 30.0, 600.0, False, False)  # approach: .328655 - 30 / 600 = .278655
    assert chi[9] == pytest.approx(0.278655)
    assert not close_random_span(chi, ref, 9, 60.0, 600.0, False, True)  # approach: nothing at the next draw
    assert chi[9] == pytest.approx(0.278655)
    assert not close_random_span(chi, ref, -1, 60.0, 600.0, True, True)  # no bin in use (the trial's first draw)
    assert chi[9] == pytest.approx(0.278655)


def test_random_held_policy_counts_the_lead_after_the_approach():
    # the policy with random_correction "held": bin drawn at 10 s, approach ends at 25 s, lead until 70 s;
    # chi_k is untouched at 25 s and loses 60 / 600 = 0.1 at the next draw (70 s), before that draw.
    held = CarefulnessConfig(random_correction="held")
    assert CarefulnessConfig().random_correction == "held"  # the default
    pol = RandomCarefulness(held, np.random.default_rng(5), TRIAL_S)
    pol.begin_approach(10.0)
    k = pol.bin
    pol.end_approach(25.0)
    assert pol.chi == list(REFERENCE_CAREFULNESS)
    pol.begin_approach(70.0)
    expect = list(REFERENCE_CAREFULNESS)
    expect[k] = max(0.0, expect[k] - 60.0 / TRIAL_S)
    assert pol.chi == pytest.approx(expect)
    # "approach" corrects by the approach's 15 s at its end, and nothing at the next draw
    pol = RandomCarefulness(CarefulnessConfig(random_correction="approach"), np.random.default_rng(5), TRIAL_S)
    pol.begin_approach(10.0)
    pol.end_approach(25.0)
    expect = list(REFERENCE_CAREFULNESS)
    expect[k] = max(0.0, expect[k] - 15.0 / TRIAL_S)
    assert pol.chi == pytest.approx(expect)
    pol.begin_approach(70.0)
    assert pol.chi == pytest.approx(expect)


def test_random_held_time_share_follows_the_reference_when_careful_approaches_last_longer():
    # With "held", the correction counts the whole time at a value; over a whole trial of phases where the
    # careful ones last longer (5 s + 25 s x a) and each is followed by a lead of 10 s, the trial's time per bin
    # comes nearer the reference than with "approach", which empties at most the approaches' share of chi.
    def mean_over_trials(cfg):
        centres = np.asarray(bin_centres())
        means = []
        for trial in range(200):
            pol = RandomCarefulness(cfg, np.random.default_rng(300 + trial), TRIAL_S)
            t = 0.0
            weighted = 0.0
            while t < TRIAL_S:
                pol.begin_approach(t)
                length = min(5.0 + 25.0 * pol.value, TRIAL_S - t)
                pol.end_approach(t + length)
                length += min(10.0, TRIAL_S - t - length)
                weighted += centres[pol.bin] * length
                t += length
            means.append(weighted / TRIAL_S)
        return float(np.mean(means))

    ref_mean = float(REF @ np.asarray(bin_centres()))
    approach = mean_over_trials(CarefulnessConfig(random_correction="approach"))
    held = mean_over_trials(CarefulnessConfig(random_correction="held"))
    assert held < approach
    assert abs(held - ref_mean) < abs(approach - ref_mean)
