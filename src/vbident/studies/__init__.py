"""`vbident reproduce`: the paper's case studies and a synthetic field study, side by side with
the published numbers (results.json, report.md and plots in one folder)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

from vbident.studies.paper import TABLE_TITLES, paper_cases, paper_slab, run_case, sensitivity_study

__all__ = ["reproduce"]


def _fmt(v, digits=4):
    if v is None:
        return ""
    if isinstance(v, float) and (abs(v) >= 1e5 or (0 < abs(v) < 1e-3)):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g}" if isinstance(v, float) else str(v)


def _report(rows: list[dict], elapsed: float, quick: bool, sens) -> str:
    lines = ["# Reproduction of Deng & Cai (2009)", "",
             f"{'Quick' if quick else 'Full'} run, {elapsed:.0f} s. Errors are Eq. 28, |identified - true| / true x 100 %; "
             "'paper' is the error the paper reports for the same case. Setting: the 12 m slab (E = 210 GPa as "
             "printed, 50 modes as truth), SDOF M = 5,000 kg, K = 1.0e6 N/m, C = 500 N s/m at 10 m/s on route R2, "
             "good road (ISO class B, seed 1), station S5 unless the table varies it; bounds 0.1x-10x, initial "
             "values one third of the truth; optimiser DE + least-squares polish.", ""]
    tables = sorted({r["table"] for r in rows}, key=lambda t: int(t))
    for t in tables:
        title = TABLE_TITLES.get(t, "field study after Section 5 (synthetic: no measured data is available)")
        lines += [f"## Table {t}: {title}", "",
                  "| case | response | parameter | true | identified | error % | paper error % | std (rel.) |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if r["table"] != t:
                continue
            lines.append(f"| {r['case']} | {r['response']} | {('v%d.' % r['vehicle']) if t in ('6', '7') else ''}"
                         f"{r['parameter']} | {_fmt(r['true'], 6)} | {_fmt(r['identified'], 7)} | "
                         f"{_fmt(r['error_pct'], 3)} | {_fmt(r['paper_error_pct'], 4)} | {_fmt(r['relative_std'], 2)} |")
        lines.append("")
    if sens is not None:
        lines += ["## Figs. 5-7: sensitivity of the S5 responses to +10 % in M, K, C", "",
                  "| parameter | deflection | acceleration | strain |", "|---|---|---|---|"]
        for i, label in enumerate(sens.labels):
            lines.append(f"| {label} | " + " | ".join(f"{100 * v:.3g} %" for v in sens.relative_change[i]) + " |")
        lines.append("")
    return "\n".join(lines)


def _plot_tables(rows: list[dict], out: Path) -> list[Path]:
    """table<N>.png in ``out`` for every table of ``rows`` (vbident.plots.plot_reproduction_table)."""
    from vbident.plots import plot_reproduction_table

    paths = []
    for t in sorted({r["table"] for r in rows}, key=lambda t: int(t)):
        path = out / f"table{t}.png"
        plot_reproduction_table(rows, t, path=path)
        paths.append(path)
    return paths


def reproduce(out_dir: str | Path, quick: bool = False, field: bool = True,
              progress: Callable[[str], None] | None = None) -> dict:
    """Run the case studies; write results.json, report.md and the plots into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    slab = paper_slab()
    rows = []
    for case in paper_cases(quick):
        if progress:
            progress(f"Table {case.table}: {case.case}")
        rows += run_case(case, slab)
    sens = sensitivity_study(slab, out)
    fig13 = None
    if field:
        from vbident.studies.field import run_field
        if progress:
            progress("field study (Table 11)")
        field_rows, fig13 = run_field(quick=quick)
        rows += field_rows
    elapsed = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps({"quick": quick, "elapsed_s": elapsed, "rows": rows}, indent=1))
    (out / "report.md").write_text(_report(rows, elapsed, quick, sens))
    _plot_tables(rows, out)
    if fig13:
        from vbident.plots import plot_identification
        channels = [(k, "displacement" if "deflection" in k else "strain", *fig13[k])
                    for k in ("S4_deflection", "S4_strain")]
        plot_identification(fig13["time"], channels, [], path=out / "fig13_field_fit.png",
                            title="Fig. 13 (synthetic field study): measured vs reconstructed at S4")
    return {"rows": rows, "elapsed_s": elapsed}
