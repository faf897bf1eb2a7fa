"""``vbident report``: a static HTML report of a results store.

Gross-weight histogram, the error of our gross weight and of the Moses B-WIM estimate where the
truth is known (synthetic traffic, or calibration trucks), by speed band and road class, the
accuracy class each reaches, and the overweight vehicles. Every value taken from the database
is HTML-escaped; figures (vbident.plots, matplotlib's object API: no backend is selected) are
PNG embedded as data URIs, so the report is one file.

Accuracy classes (COST 323, gross vehicle weight; ``vbident.monitor.accuracy``): for every
set, the empirical class (95 % of the errors within the tolerance) and the COST 323-style class
(a 95 % lower confidence bound pi on the share within the tolerance, from the sample's mean,
standard deviation and size, at least ``pi0``).
"""

from __future__ import annotations

import base64
import html
import io
from collections import Counter
from pathlib import Path

import numpy as np

from vbident.monitor.accuracy import accuracy_class, confidence_class

__all__ = ["write_report", "accuracy_class", "confidence_class"]


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _confidence(errors, pi0: float) -> str:
    name, pi = confidence_class(errors, pi0)
    return name if name == "–" else f"{name}, {pi:.3f}"


def _table(header, rows) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def write_report(db: str | Path, out: str | Path, overweight_kN: float = 300.0, pi0: float = 0.95) -> Path:
    """Write the HTML report of the store ``db`` to ``out``; ``pi0``: the minimum share within
    the tolerance for the COST 323-style class (set it from the specification's table for the
    test conditions)."""
    from vbident.monitor.store import Store
    from vbident.plots import plot_gross_weights, plot_weight_errors
    with Store(db) as s:
        veh = [dict(r) for r in s.rows(
            "SELECT v.*, e.timestamp, e.bridge_id FROM vehicles v JOIN events e USING (event_id) "
            "WHERE e.status = 'done' ORDER BY v.event_id, v.vehicle")]
        counts = {k: s.count(k) for k in ("done", "failed", "pending")}
        failed = [dict(r) for r in s.rows("SELECT event_id, error FROM events WHERE status = 'failed' ORDER BY event_id")]

    def err(v, key):
        t = v.get("true_gross_weight_N")
        x = v.get(key)
        return None if (t in (None, 0) or x is None) else (x - t) / t * 100.0

    calibrated = any(v.get("bwim_calibrated_gross_weight_N") is not None for v in veh)
    bwim_key = "bwim_calibrated_gross_weight_N" if calibrated else "bwim_gross_weight_N"
    bwim_label = "B-WIM (calibrated lines)" if calibrated else "B-WIM (model lines)"
    for v in veh:
        v["err"] = err(v, "gross_weight_N")
        v["bwim_err"] = err(v, bwim_key)
    parts = [f"<h1>vbident monitoring report</h1><p>{counts['done']} events identified, {counts['failed']} failed, "
             f"{counts['pending']} pending; {len(veh)} vehicles.</p>"]
    if veh:
        fig = plot_gross_weights([v["gross_weight_N"] for v in veh])
        parts.append(f'<h2>Gross vehicle weight</h2><img alt="gross weight histogram" src="{_png(fig)}">')
    known = [v for v in veh if v["err"] is not None]
    if known:
        fig = plot_weight_errors([v["err"] for v in known],
                                 [v["bwim_err"] for v in known if v["bwim_err"] is not None], bwim_label)
        parts.append(f'<h2>Error against the truth</h2><img alt="error histogram" src="{_png(fig)}">')
        per_event = Counter(v["event_id"] for v in veh)
        groups = [("all", known), ("one vehicle on the bridge", [v for v in known if per_event[v["event_id"]] == 1]),
                  ("several vehicles on the bridge", [v for v in known if per_event[v["event_id"]] > 1])]
        for lo, hi in ((0, 15), (15, 22), (22, 100)):
            groups.append((f"speed {lo}-{hi} m/s", [v for v in known if lo <= (v["speed_mps"] or 0) < hi]))
        for rc in sorted({str(v["road_class"]) for v in known}):
            groups.append((f"road class {rc}", [v for v in known if str(v["road_class"]) == rc]))
        rows = []
        for name, g in groups:
            if not g:
                continue
            e = np.array([v["err"] for v in g])
            bw = [v["bwim_err"] for v in g if v["bwim_err"] is not None]
            rows.append((name, len(g), f"{np.mean(e):+.2f}", f"{np.std(e):.2f}", accuracy_class(e),
                         _confidence(e, pi0), f"{np.mean(bw):+.2f}" if bw else "–", f"{np.std(bw):.2f}" if bw else "–",
                         accuracy_class(bw), _confidence(bw, pi0)))
        parts.append(f"<h2>Accuracy (COST 323 gross-weight classes)</h2><p>empirical: 95 % of the errors within "
                     f"the tolerance; COST 323: the 95 % lower confidence bound pi on the share within the tolerance "
                     f"(normal errors, from the set's mean, standard deviation and size) is at least pi0 = {pi0:g}.</p>" +
                     _table(["set", "vehicles", "mean error %", "std %", "class (empirical)", "class (COST 323, pi)",
                             f"{bwim_label} mean %", "std %", "class (empirical)", "class (COST 323, pi)"],
                            rows))
    over = [v for v in veh if v["gross_weight_N"] > overweight_kN * 1e3]
    parts.append(f"<h2>Overweight vehicles (identified gross weight above {overweight_kN:g} kN)</h2>" +
                 _table(["event", "vehicle", "time", "gross weight kN", "std kN", f"{bwim_label} kN", "speed m/s"],
                        [(v["event_id"], v["vehicle"], v["timestamp"], f"{v['gross_weight_N'] / 1e3:.1f}",
                          f"{(v['gross_weight_std_N'] or 0) / 1e3:.1f}",
                          "–" if v[bwim_key] is None else f"{v[bwim_key] / 1e3:.1f}",
                          f"{v['speed_mps']:.1f}") for v in over]))
    if failed:
        parts.append("<h2>Failed events</h2>" + _table(["event", "reason"], [(f["event_id"], f["error"]) for f in failed]))
    doc = ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>vbident monitoring report</title>"
           "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto}table{border-collapse:collapse}"
           "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}</style></head><body>"
           + "".join(parts) + "</body></html>")
    out = Path(out)
    out.write_text(doc, encoding="utf-8")
    return out
