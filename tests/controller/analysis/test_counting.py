"""The one rule for what counts (controller/analysis/counting.py) on hand-made trial records, the
alternation of the queued trials' modes (server/scheduling.py), a number typed with a decimal comma
(server/session_values.py), the session fields and notes in the CSV and the report
(controller/analysis/export.py), and a trial's real end (server/tank/real_end.py)."""

from __future__ import annotations

import csv
import io

import pytest

from controller.analysis.counting import NEVER_STARTED, analysed_counts, what_counts
from controller.analysis.export import report_html, trials_csv
from controller.analysis.results import experiment_results
from controller.trial_log import Event
from server.scheduling import alternated_modes
from server.session_values import parse_number, session_value
from server.tank.real_end import end_text, with_real_end


def rec(i, mode="competent", status="completed", duration_s=600.0, **extra):
    summary = {"duration_s": duration_s, "follow_total_s": 10.0, "follow_mean_s": 5.0, "approach_count": 3,
               "follow_by_approach_s": [1.0], "left_start_box_s": None if duration_s == 0 else 20.0, "notes": []}
    return {"trial_id": i, "fish_tag": f"F{i}", "body_size_mm": None, "mode": mode, "status": status,
            "summary": summary, "series": None, "problem": None, "started": True, **extra}


def test_one_rule_decides_analysed_and_left_out_with_reasons():
    records = [rec(1), rec(2, "fixed", "stopped"), rec(3, status="stopped", duration_s=0.0),
               rec(4, "fixed", excluded=True, excluded_reason="water at 29 °C"),
               rec(5, status="aborted"), rec(6, "fixed", "aborted", started=False), rec(7, status="queued"),
               rec(8, "fixed", "interrupted")]
    used, left = what_counts(records, ("completed", "stopped"))
    assert [r["trial_id"] for r in used] == [1, 2]
    why = {r["trial_id"]: r["reason"] for r in left}
    assert set(why) == {3, 4, 5, 8}  # the removed (6) and the queued (7) are not listed at all
    assert why[3] == NEVER_STARTED
    assert why[4] == "excluded by the experimenter: water at 29 °C"
    assert "never analysed" in why[5] and "not among the statuses analysed" in why[8]
    assert analysed_counts(records, ["competent", "fixed"], ("completed", "stopped")) == {"competent": 1, "fixed": 1}
    res = experiment_results(records, ["competent", "fixed"])
    assert res["N"] == {"competent": 1, "fixed": 1} and res["left_out"] == left


def test_a_foreign_file_without_stages_always_has_a_trial_proper():
    used, _ = what_counts([rec(1, duration_s=300.0)], ("completed",))
    assert used


@pytest.mark.parametrize("ran, n, first, expected", [
    (["fixed"], 3, "fixed", ["competent", "fixed", "competent"]),  # after removing the 2nd of f, c, f, c
    ([], 3, "fixed", ["fixed", "competent", "fixed"]),
    (["competent", "competent"], 3, "competent", ["fixed", "fixed", "competent"]),  # the balance first
])
def test_the_modes_of_waiting_trials_alternate(ran, n, first, expected):
    assert alternated_modes(ran, n, first, "fixed") == expected
    assert alternated_modes(ran, n, first, None) == ["competent"] * n  # a pre-trial


def test_numbers_take_a_decimal_comma_and_refuse_words():
    assert parse_number("26,5") == 26.5 and parse_number(" 26.5 ") == 26.5 and parse_number("-1") == -1.0
    assert parse_number("26,5,1") is None and parse_number("warm") is None and parse_number("1e400") is None
    field = {"name": "water temperature", "kind": "number", "unit": "°C"}
    assert session_value("water temperature", field, "26,5") == 26.5
    assert session_value("experimenter", {"name": "experimenter", "kind": "text", "unit": None}, " A ") == "A"
    from fastapi import HTTPException

    with pytest.raises(HTTPException) as err:
        session_value("water temperature", field, "warm")
    assert err.value.status_code == 422 and "°C" in err.value.detail and "26,5" in err.value.detail


def test_session_fields_and_notes_are_columns_of_the_csv_and_in_the_report():
    fields = [{"name": "experimenter", "kind": "text", "unit": None},
              {"name": "water temperature", "kind": "number", "unit": "°C"}]
    records = [rec(1, session={"experimenter": "A. Person", "water temperature": 26.5},
                   experimenter_notes=["lid put back late"]), rec(2, "fixed", session={"light": "300"})]
    res = experiment_results(records, ["competent", "fixed"], session_fields=fields)
    rows = list(csv.DictReader(io.StringIO(trials_csv(res))))
    assert rows[0]["experimenter [text]"] == "A. Person" and rows[0]["water temperature [°C]"] == "26.5"
    assert rows[1]["water temperature [°C]"] == "" and rows[1]["light [text]"] == "300"
    assert rows[0]["experimenter_notes [text (JSON list)]"] == '["lid put back late"]'
    assert res["trials"][0]["session"]["water temperature"] == 26.5
    html = report_html(res, {}, "E")
    assert "water temperature (°C)" in html and "26.5" in html and "lid put back late" in html


def test_the_real_end_of_an_interrupted_trial_is_in_its_summary_and_events():
    # one vocabulary (test_vocabulary_events): the ending event is the stage event with a typed end_reason,
    # not a text that starts with "ended ("; its end_reason and its text both say the real end
    events = [Event(1.0, "stage", "acclimatisation", stage="acclimatisation"),
              Event(9.0, "stage", "ended (aborted): the service stopped", stage="ended", end_reason="aborted"),
              Event(9.0, "note", "ended (aborted) in a note stays")]
    summary, fixed = with_real_end("interrupted", {"status": "aborted", "duration_s": 3.0}, events)
    assert summary["status"] == "interrupted"
    assert [e.text for e in fixed] == ["acclimatisation", "ended (interrupted): the service stopped",
                                       "ended (aborted) in a note stays"]
    assert [e.end_reason for e in fixed] == [None, "interrupted", None]
    assert end_text("ended (completed): x", "completed") == "ended (completed): x"
