"""The trial record (controller/analysis/trial_record.py): every producer gives the keys it declares."""

from __future__ import annotations

from controller.analysis.counting import what_counts
from controller.analysis.trial_record import LeftOut, TrialRecord
from controller.study import trial_records


def declared(record_type) -> tuple[set[str], set[str]]:
    """(required keys, all keys) of a TypedDict."""
    return set(record_type.__required_keys__), set(record_type.__annotations__)


def test_the_study_gives_records_with_the_declared_keys():
    summary = {"trial_index": 4, "seed": 9, "mode": "competent", "status": "completed", "duration_s": 600.0}
    aborted = {"trial_index": 5, "seed": 10, "mode": None, "status": None}
    recs = trial_records([{"summary": summary, "series": None, "body_size_mm": 27.5}, {"summary": aborted}])
    required, known = declared(TrialRecord)
    for r in recs:
        assert required <= set(r) <= known, set(r) ^ required
    assert recs[0]["trial_id"] == 5 and recs[0]["summary"] is summary and recs[0]["body_size_mm"] == 27.5
    assert recs[1]["status"] == "aborted" and recs[1]["summary"] is None


def test_what_is_left_out_has_the_declared_keys():
    recs = [TrialRecord(trial_id=1, mode="fixed", status="aborted", summary=None, problem=None),
            TrialRecord(trial_id=2, mode="fixed", status="completed", summary={"duration_s": 10.0}, problem=None,
                        excluded=True, excluded_reason="the fish jumped")]
    used, left_out = what_counts(recs, ["completed"])
    assert used == []
    required, known = declared(LeftOut)
    assert [e["trial_id"] for e in left_out] == [1, 2]
    for e in left_out:
        assert required <= set(e) <= known
    assert left_out[1]["excluded"] is True and left_out[1]["reason"].endswith(": the fish jumped")
