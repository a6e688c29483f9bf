"""The mode alternation rule (docs/method.md §2), as the pure function the service uses."""

from __future__ import annotations

from server.scheduling import choose_mode


def test_fewer_trials_win():
    # competent 3, fixed 1 -> fixed; competent 0, random 2 -> competent (the last mode does not matter)
    assert choose_mode({"competent": 3, "fixed": 1}, "fixed", "competent", "fixed") == "fixed"
    assert choose_mode({"random": 2}, "random", "competent", "random") == "competent"


def test_a_tie_goes_to_the_opposite_of_the_last():
    assert choose_mode({"competent": 2, "inverse": 2}, "inverse", "competent", "inverse") == "competent"
    assert choose_mode({"competent": 2, "inverse": 2}, "competent", "competent", "inverse") == "inverse"


def test_the_first_trial_gets_first_mode():
    assert choose_mode({}, None, "competent", "fixed") == "competent"
    assert choose_mode({}, None, "fixed", "fixed") == "fixed"


def test_a_sequence_alternates_and_stays_balanced():
    counts: dict[str, int] = {}
    last = None
    seq = []
    for _ in range(7):
        m = choose_mode(counts, last, "random", "random")
        counts[m] = counts.get(m, 0) + 1
        last = m
        seq.append(m)
    assert seq == ["random", "competent"] * 3 + ["random"]
    # an aborted trial is simply not counted: with competent 1 and random 1 after an aborted random,
    # the last counted trial decides
    assert choose_mode({"competent": 1, "random": 1}, "competent", "competent", "random") == "random"
