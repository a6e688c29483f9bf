"""The per-trial summary's keys as people read them: one label and one unit per key, defined here once
(docs/analysis.md lists what each key means). The panel's trial and results pages take them from
GET /api/meta ``measures``; the unit is None for counts, scores and names."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Measure:
    key: str  # the summary's key (controller/analysis/summary.py)
    label: str
    unit: str | None = None

    def public(self) -> dict:
        return {"key": self.key, "label": self.label, "unit": self.unit}


MEASURES: tuple[Measure, ...] = (
    Measure("mode", "Mode"),
    Measure("status", "Status"),
    Measure("fish", "Fish (in the track)"),
    Measure("frequency_hz", "Frame rate", "Hz"),
    Measure("file_duration_s", "Recorded", "s"),
    Measure("duration_s", "Trial duration", "s"),
    Measure("left_start_box_s", "Left the start box at (s since placed)", "s"),
    Measure("follow_episodes", "Follow episodes (start–end)", "s"),
    Measure("follow_count", "Follow episodes"),
    Measure("follow_total_s", "Total following", "s"),
    Measure("follow_mean_s", "Mean follow episode", "s"),
    Measure("approach_count", "Approach phases"),
    Measure("approaches_before_follow", "Approaches before following"),
    Measure("follow_before_approaches_s", "… counted until this much following", "s"),
    Measure("approach_duration_mean_s", "Mean approach duration", "s"),
    Measure("follow_by_approach_s", "Following after each approach", "s"),
    Measure("avoidance_mean", "Mean avoidance score"),
    Measure("carefulness_mean", "Mean carefulness"),
    Measure("robot_speed_approach_mean", "Mean robot speed in approach", "cm/s"),
    Measure("fish_speed_approach_mean", "Mean fish speed in approach", "cm/s"),
    Measure("fish_speed_mean", "Mean fish speed", "cm/s"),
)
MEASURE_BY_KEY = {m.key: m for m in MEASURES}
