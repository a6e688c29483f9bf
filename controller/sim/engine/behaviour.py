"""The behaviour in the compiled trial (docs/method.md §2-§7): behaviour/machine.py's Behaviour for one fish.

Its state is one array (layout BEHAVIOUR_STATE, ``bs``); its rules are the model's: the scores and the
carefulness (controller.metrics.score_step, carefulness_step), the transitions (approach_transition,
lead_transition), the targets (approach_target, lead_target, milling_target) and the random mode's bins
(draw_approach_bin, close_random_span). ``mode``: 0 competent, 1 fixed, 2 random, 3 inverse.
"""

from __future__ import annotations

import math

from controller.behaviour.approach import approach_speed_cap_cm_s, approach_target, approach_transition
from controller.behaviour.carefulness import bin_centre, close_random_span, draw_approach_bin, reset_chi
from controller.behaviour.lead import LEAD_NEW_BURST, first_lead_corner, lead_target, lead_transition
from controller.behaviour.milling import milling_target
from controller.metrics import carefulness_step, score_step
from controller.sim.engine.cache import inlined
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)

MODE_COMPETENT, MODE_FIXED, MODE_RANDOM, MODE_INVERSE = 0, 1, 2, 3


@inlined
def initial_state(bs, bp, mode):
    """Behaviour.__init__: milling, the mode's first carefulness, the initial scores."""
    bs.fill(0.0)
    bs[BS_phase] = PH_MILLING
    bs[BS_care] = bp[B_fixed_value] if mode == MODE_FIXED else bp[B_care_initial]
    bs[BS_rbin] = -1.0
    bs[BS_rt0] = -1.0
    bs[BS_cap] = bp[B_mill_cap]
    bs[BS_avoid] = bp[B_sc_e0]
    bs[BS_follow] = bp[B_sc_o0]


@inlined
def _approach_cap(bs, bp):
    return approach_speed_cap_cm_s(bs[BS_care], bp[B_v_max], bp[B_speed_base], bp[B_speed_norm])


@inlined
def _begin_approach(bs, bp, chi, reference, mode, brng, t):
    """Behaviour._enter_approach: phase APPROACH; the random mode draws its bin (policy.begin_approach)."""
    bs[BS_phase] = PH_APPROACH
    bs[BS_near_steps] = 0.0
    if mode == MODE_RANDOM:
        if bs[BS_has_t0] != 0.0 and close_random_span(chi, reference, int(bs[BS_rbin]), t - bs[BS_rt0],
                                                      bp[B_trial_duration_s], bp[B_random_held] != 0.0, True):
            bs[BS_has_t0] = 0.0
        k = draw_approach_bin(chi, reference, brng.random())
        bs[BS_rbin] = k
        bs[BS_care] = bin_centre(k, chi.size)
        bs[BS_rt0] = t
        bs[BS_has_t0] = 1.0
    bs[BS_cap] = _approach_cap(bs, bp)


@inlined
def _end_approach(bs, bp, chi, reference, mode, t):
    """policy.end_approach: the random mode corrects chi for the bin it used (close_random_span)."""
    if mode == MODE_RANDOM and bs[BS_has_t0] != 0.0:
        if close_random_span(chi, reference, int(bs[BS_rbin]), t - bs[BS_rt0], bp[B_trial_duration_s],
                             bp[B_random_held] != 0.0, False):
            bs[BS_has_t0] = 0.0


@inlined
def start_trial(bs, bp, chi, reference, mode, brng, t):
    """Behaviour.start_trial: scores and the policy reset, phase APPROACH."""
    bs[BS_avoid] = bp[B_sc_e0]
    bs[BS_follow] = bp[B_sc_o0]
    bs[BS_primed] = 0.0
    if mode == MODE_COMPETENT or mode == MODE_INVERSE:
        bs[BS_care] = bp[B_care_initial]
    elif mode == MODE_RANDOM:
        reset_chi(chi, reference)
        bs[BS_rbin] = -1.0
        bs[BS_care] = bp[B_care_initial]
        bs[BS_has_t0] = 0.0
    bs[BS_far_steps] = 0.0
    _begin_approach(bs, bp, chi, reference, mode, brng, t)


@inlined
def _update_scores(bs, bp, mode, fx, fy, rx, ry, dt):
    """ScoreState.update and policy.update (docs/method.md §3, §4); returns the fish's distance."""
    dx = fx - rx
    dy = fy - ry
    dist = math.sqrt(dx * dx + dy * dy)
    if bs[BS_primed] != 0.0:
        _, _, _, avoid, follow = score_step(dt, bp[B_sc_lo], bp[B_sc_hi], bp[B_sc_beta_e], bp[B_sc_scale_e],
                                            bp[B_sc_beta_o], bp[B_sc_scale_o], bp[B_sc_decay_o], bs[BS_sfx],
                                            bs[BS_sfy], bs[BS_srx], bs[BS_sry], fx, fy, dist < bp[B_sc_zone],
                                            bs[BS_avoid], bs[BS_follow])
        bs[BS_avoid] = avoid
        bs[BS_follow] = follow
        if mode == MODE_COMPETENT or mode == MODE_INVERSE:
            bs[BS_care] = carefulness_step(bs[BS_care], avoid, bp[B_care_eta], bp[B_care_base], dt,
                                           bp[B_care_sign], bp[B_care_printed] != 0.0)
    else:
        bs[BS_primed] = 1.0
    bs[BS_sfx] = fx
    bs[BS_sfy] = fy
    bs[BS_srx] = rx
    bs[BS_sry] = ry
    return dist


@inlined
def _lead_step(bs, bp, corners, rx, ry, dist):
    """LeadState.target: the current burst's target (docs/method.md §6)."""
    x, y, k, is_corner, _, outcome = lead_target(
        corners, int(bs[BS_corner_index]), bs[BS_has_burst] != 0.0, bs[BS_burst_x], bs[BS_burst_y],
        bs[BS_burst_is_corner] != 0.0, rx, ry, dist, bp[B_burst_cm], bp[B_wait_within], bp[B_burst_done_cm],
        bp[B_lx], bp[B_ly])
    bs[BS_corner_index] = k
    bs[BS_burst_is_corner] = 1.0 if is_corner else 0.0
    if outcome == LEAD_NEW_BURST or bs[BS_has_burst] == 0.0:
        bs[BS_burst_x] = x
        bs[BS_burst_y] = y
        bs[BS_has_burst] = 1.0
    return x, y


@inlined
def _command(bs, bp, x, y, cap):
    """Behaviour._decide: the target clamped inside the walls, and the speed cap."""
    lx = bp[B_lx]
    ly = bp[B_ly]
    bs[BS_has_target] = 1.0
    bs[BS_tx] = min(max(x, -lx), lx)
    bs[BS_ty] = min(max(y, -ly), ly)
    bs[BS_cmd_cap] = cap


@inlined
def trial_step(bs, bp, corners, chi, reference, mode, brng, t, dt, fx, fy, fh, rx, ry):
    """Behaviour.step: scores, carefulness, the phase's transition, then its target (docs/method.md §3-§6)."""
    dist = _update_scores(bs, bp, mode, fx, fy, rx, ry, dt)
    if bs[BS_phase] == PH_APPROACH:
        near, go = approach_transition(int(bs[BS_near_steps]), dist, bp[B_comfort], bp[B_too_close],
                                       bp[B_lead_after], dt)
        bs[BS_near_steps] = near
        if go:  # Behaviour._enter_lead
            _end_approach(bs, bp, chi, reference, mode, t)
            bs[BS_phase] = PH_LEAD
            bs[BS_far_steps] = 0.0
            bs[BS_corner_index] = first_lead_corner(corners, rx, ry, fx, fy, bp[B_first_away] != 0.0)
            bs[BS_has_burst] = 0.0
            bs[BS_burst_is_corner] = 0.0
    else:
        far, go = lead_transition(int(bs[BS_far_steps]), dist, bp[B_wait_within], bp[B_lose_after], dt)
        bs[BS_far_steps] = far
        if go:
            _begin_approach(bs, bp, chi, reference, mode, brng, t)
    if bs[BS_phase] == PH_APPROACH:  # Behaviour._approach_decision
        h = fh if fh == fh else 0.0
        x, y = approach_target(fx, fy, h, rx, ry, bs[BS_care], bp[B_target_d], bp[B_max_turn])
        bs[BS_cap] = _approach_cap(bs, bp)
    else:  # Behaviour._lead_decision
        x, y = _lead_step(bs, bp, corners, rx, ry, dist)
        bs[BS_cap] = bp[B_lead_cap]
    _command(bs, bp, x, y, bs[BS_cap])


@inlined
def stop(bs, bp, chi, reference, mode, t):
    """Behaviour.stop: phase STOPPED, no target."""
    if bs[BS_phase] != PH_STOPPED:
        if bs[BS_phase] == PH_APPROACH:
            _end_approach(bs, bp, chi, reference, mode, t)
        bs[BS_phase] = PH_STOPPED
    bs[BS_has_target] = 0.0
    bs[BS_cmd_cap] = 0.0


@inlined
def mill(bs, bp, rx, ry):
    """Behaviour.mill: phase MILLING, the target ahead on the milling circle (docs/method.md §2)."""
    bs[BS_phase] = PH_MILLING
    x, y = milling_target(rx, ry, bp[B_mill_cx], bp[B_mill_cy], bp[B_mill_r], bp[B_mill_ahead])
    _command(bs, bp, x, y, bp[B_mill_cap])
