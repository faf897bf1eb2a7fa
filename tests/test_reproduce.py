"""`vbident reproduce --quick`: the paper's accuracies where the setting is the same."""

import json

import pytest


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    from typer.testing import CliRunner

    from vbident.cli import app
    out = tmp_path_factory.mktemp("repro")
    mp = pytest.MonkeyPatch()
    mp.setenv("VBIDENT_CACHE_DIR", str(tmp_path_factory.mktemp("fe-cache")))
    r = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out)])
    mp.undo()
    assert r.exit_code == 0, r.output
    return out, json.loads((out / "results.json").read_text())["rows"]


def rows_of(rows, table, case=None, response=None):
    return {r["parameter"]: r for r in rows if r["table"] == table and (case is None or r["case"] == case)
            and (response is None or r["response"] == response)}


def test_noise_free_mass_and_stiffness_within_0_1_percent(quick):
    _, rows = quick
    s5 = rows_of(rows, "3", "S5", "deflection")
    assert s5["mass"]["error_pct"] < 0.1 and s5["stiffness"]["error_pct"] < 0.1
    assert s5["damping"]["error_pct"] < 5.0
    # Table 2: 20 modes in the model against 50 as truth still gives M and K within 0.1 %
    m20 = rows_of(rows, "2", "20 modes", "deflection")
    assert m20["mass"]["error_pct"] < 0.1 and m20["stiffness"]["error_pct"] < 0.1


def test_five_percent_noise_mass_within_5_percent(quick):
    _, rows = quick
    n5 = rows_of(rows, "10", "5 %", "deflection")
    assert n5["mass"]["error_pct"] < 5.0 and n5["stiffness"]["error_pct"] < 5.0
    assert n5["mass"]["paper_error_pct"] == pytest.approx(3.68)


def test_full_scale_truck_within_2_percent(quick):
    _, rows = quick
    t8 = rows_of(rows, "8", "two-axle truck", "acceleration")
    assert len(t8) == 10 and max(r["error_pct"] for r in t8.values()) < 2.0


def test_field_study_and_report(quick):
    out, rows = quick
    gvw = [r for r in rows if r["table"] == "11" and r["parameter"] == "gross_vehicle_weight"]
    assert {r["case"] for r in gvw} >= {"two-axle (paper), strain-updated (data's)",
                                        "two-axle (paper), deflection-updated (model error)"}
    own = next(r for r in gvw if r["case"] == "two-axle (paper), strain-updated (data's)")
    assert own["error_pct"] < 10.0                                     # paper: 3.83 %
    # the simplification fitted below 3 Hz, where it can reproduce what it is fitted to:
    # within 3 % of the gross weight (measured 0.3 %; the full band fits with J ~ 1)
    band = next(r for r in gvw if r["case"] == "two-axle (paper), below 3 Hz, strain-updated (data's)")
    assert band["error_pct"] < 3.0 and band["objective"] < 0.05 < own["objective"]
    report = (out / "report.md").read_text()
    for t in ("Table 2", "Table 3", "Table 8", "Table 10", "Table 11", "Figs. 5-7"):
        assert t in report
    for png in ("table2.png", "table8.png", "figs5-7_sensitivity.png", "fig13_field_fit.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
