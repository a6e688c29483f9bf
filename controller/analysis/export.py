"""An experiment's results as files: the per-trial CSV (one row per trial, units in the header) and the
self-contained HTML report (the comparison sentences, the tables and the figures embedded as SVG, no
network). Pure: strings in, strings out."""

from __future__ import annotations

import csv
import html
import io
import json
from collections.abc import Mapping

from controller.analysis.figures import FIGURES, TITLES

LEADING = ("trial_id", "fish_tag", "body_size_mm", "mode", "status")
UNITS = {"frequency_hz": "Hz", "avoidance_mean": "0-1", "carefulness_mean": "0-1", "fish": "name",
         "robot_speed_approach_mean": "cm/s", "fish_speed_approach_mean": "cm/s", "fish_speed_mean": "cm/s",
         "follow_count": "count", "approach_count": "count", "approaches_before_follow": "count",
         "trial_id": "id", "fish_tag": "tag", "mode": "name", "status": "name",
         "follow_episodes": "s (JSON [[start, end], ...])", "follow_by_approach_s": "s (JSON list)",
         "notes": "text (JSON list)"}


# the report's words for the per-trial measures (the panel's, web/pages/trial.js)
LABELS = {"duration_s": "trial duration (s)", "left_start_box_s": "left the start box at (s since placed)",
          "follow_count": "follow episodes", "follow_total_s": "total following (s)",
          "follow_mean_s": "mean follow episode (s)", "approach_count": "approach phases",
          "approaches_before_follow": "approaches before following", "approach_duration_mean_s": "mean approach duration (s)",
          "avoidance_mean": "mean avoidance score", "carefulness_mean": "mean carefulness",
          "robot_speed_approach_mean": "mean robot speed in approach (cm/s)",
          "fish_speed_approach_mean": "mean fish speed in approach (cm/s)", "fish_speed_mean": "mean fish speed (cm/s)",
          "trial_id": "trial", "fish_tag": "fish", "mode": "mode", "status": "status", "body_size_mm": "body size (mm)"}


def label(key: str) -> str:
    """A measure in words for the report (``follow_mean_s`` -> "mean follow episode (s)")."""
    if key in LABELS:
        return LABELS[key]
    u = unit(key)
    words = key.removesuffix("_cm_s").removesuffix("_mm").removesuffix("_cm").removesuffix("_s").replace("_", " ")
    return f"{words} ({u})" if u not in ("-", "name", "id", "tag") else words


def unit(column: str) -> str:
    """The unit of a per-trial column (documented in docs/analysis.md)."""
    if column in UNITS:
        return UNITS[column]
    for suffix, u in (("_cm_s", "cm/s"), ("_mm", "mm"), ("_cm", "cm"), ("_s", "s")):
        if column.endswith(suffix):
            return u
    return "-"


SESSION_KEYS = ("session", "experimenter_notes")  # the row's session values and notes, written apart


def columns(rows: list[dict]) -> list[str]:
    cols = list(LEADING)
    for r in rows:
        for k in r:
            if k not in cols and k not in SESSION_KEYS:
                cols.append(k)
    return cols


def session_header(field: Mapping) -> str:
    """A session field's CSV header: ``name [unit]`` (a text field: ``name [text]``)."""
    return f"{field['name']} [{field.get('unit') or field.get('kind') or 'text'}]"


def session_columns(results: Mapping) -> list[dict]:
    """The experiment's session fields, then any other field a trial recorded (as text)."""
    fields = [dict(f) for f in results.get("session_fields", [])]
    names = {f["name"] for f in fields}
    for r in results["trials"]:
        for k in (r.get("session") or {}):
            if k not in names:
                names.add(k)
                fields.append({"name": k, "kind": "text", "unit": None})
    return fields


def trials_csv(results: Mapping) -> str:
    """One row per trial of the results (the leading columns, every summary key, one column per session
    field, the trial's notes); header cells are ``name [unit]``; lists are JSON text; missing values empty."""
    rows = results["trials"]
    cols = columns(rows)
    fields = session_columns(results)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([f"{c} [{unit(c)}]" for c in cols] + [session_header(f) for f in fields]
               + ["experimenter_notes [text (JSON list)]"])
    for r in rows:
        values = r.get("session") or {}
        w.writerow(["" if r.get(c) is None else json.dumps(r[c]) if isinstance(r.get(c), (list, dict)) else r[c]
                    for c in cols] + ["" if values.get(f["name"]) is None else values[f["name"]] for f in fields]
                   + [json.dumps(r.get("experimenter_notes") or [])])
    return buf.getvalue()


def _esc(v) -> str:
    return html.escape("" if v is None else str(v))


def _num(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def comparison_rows(results: Mapping) -> list[tuple[str, str]]:
    """(summary key, paper-style sentence or what is missing), in the results' order."""
    return [(k, c.get("text") or c.get("missing", "")) for k, c in results.get("comparison", {}).items()]


def report_html(results: Mapping, figures: Mapping[str, bytes], title: str) -> str:
    """The whole report as one HTML document; ``figures``: name -> SVG bytes (embedded inline)."""
    out = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{_esc(title)}</title>",
           "<style>body{font:14px/1.4 system-ui,sans-serif;margin:2em;max-width:70em}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:.2em .5em;text-align:left}"
           "figure{margin:1.5em 0}figure svg{max-width:100%;height:auto}code{font-size:13px}</style></head><body>",
           f"<h1>{_esc(title)}</h1>"]
    n = results.get("N", {})
    out.append("<p>" + ", ".join(f"{_esc(m)}: N={k}" for m, k in n.items())
               + f"; statuses analysed: {_esc(', '.join(results.get('include', [])))}.</p>")
    if results.get("message"):
        out.append(f"<p><strong>{_esc(results['message'])}</strong></p>")
    if results.get("left_out"):
        out.append("<h2>Left out</h2><ul>" + "".join(
            f"<li>trial {r['trial_id']} ({_esc(r['status'])}): {_esc(r['reason'])}</li>" for r in results["left_out"]) + "</ul>")
    rows = comparison_rows(results)
    if rows:
        out.append("<h2>Comparison (two-sided Mann-Whitney U; CLES = P(competent &gt; control) + 0.5 P(=))</h2>"
                   "<table><thead><tr><th>measure</th><th>result</th></tr></thead><tbody>")
        out += [f"<tr><td>{_esc(label(k))}</td><td><code>{_esc(t)}</code></td></tr>" for k, t in rows]
        out.append("</tbody></table>")
    body = results.get("body_size_t")
    if body:
        out.append(f"<p>Body size (standard length), unpaired t-test: <code>{_esc(body.get('text') or body.get('missing'))}</code></p>")
    pooled = results.get("pooled") or {}
    if pooled.get("text"):
        out.append(f"<p>Pooled: {_esc(pooled['text'])}.</p>")
    if results.get("reference_distribution"):
        out.append("<h2>Reference distribution (pre-trials)</h2><table><tr><th>interval</th><th>norm. frequency</th></tr>")
        for i, f in enumerate(results["reference_distribution"]):
            lo, hi = i / 10, (i + 1) / 10
            out.append(f"<tr><td>{'[' if i == 0 else '('}{lo:.1f}, {hi:.1f}]</td><td>{f:.6f}</td></tr>")
        out.append(f"</table><p>mean carefulness {results['reference_mean']:.3f}</p>")
    per_index = [r for r in results.get("follow_by_approach_t", []) if r.get("text")]
    if per_index:
        out.append("<h2>Follow time after the k-th approach, Student t</h2><table><tr><th>k</th><th>N1/N2</th>"
                   "<th>means (s)</th><th>t</th></tr>")
        out += [f"<tr><td>{r['index']}</td><td>{r['N1']}/{r['N2']}</td><td>{_num(r['mean_1'])} / {_num(r['mean_2'])}</td>"
                f"<td>{_esc(r['text'])}</td></tr>" for r in per_index]
        out.append("</table>")
    out.append("<h2>Figures</h2>")
    for name in FIGURES:
        if name in figures:
            svg = figures[name].decode("utf-8")
            svg = svg[svg.find("<svg"):]  # drop the XML declaration and DOCTYPE
            out.append(f"<figure id='figure-{name}'>{svg}<figcaption>{_esc(TITLES[name])}</figcaption></figure>")
    trial_rows = results.get("trials", [])
    if trial_rows:
        keys = ["trial_id", "fish_tag", "mode", "status", "body_size_mm", "follow_mean_s", "follow_total_s",
                "approach_count", "avoidance_mean", "carefulness_mean"]
        out.append("<h2>Trials</h2><table><thead><tr>" + "".join(f"<th>{_esc(label(k))}</th>" for k in keys) + "</tr></thead><tbody>")
        out += ["<tr>" + "".join(f"<td>{_esc(_num(r.get(k)))}</td>" for k in keys) + "</tr>" for r in trial_rows]
        out.append("</tbody></table>")
        fields = session_columns(results)
        if fields or any(r.get("experimenter_notes") for r in trial_rows):
            out.append("<h2>Session fields and notes</h2><table><thead><tr><th>trial</th>"
                       + "".join(f"<th>{_esc(f['name'])}{' (' + _esc(f['unit']) + ')' if f.get('unit') else ''}</th>"
                                 for f in fields) + "<th>notes</th></tr></thead><tbody>")
            out += ["<tr>" + f"<td>{_esc(r['trial_id'])}</td>"
                    + "".join(f"<td>{_esc(_num((r.get('session') or {}).get(f['name'])))}</td>" for f in fields)
                    + f"<td>{_esc('; '.join(r.get('experimenter_notes') or []))}</td></tr>" for r in trial_rows]
            out.append("</tbody></table>")
    out.append("</body></html>")
    return "\n".join(out)
