"""Measured responses (CSV): reading, checks with their messages, resampling, unit sanity."""

import re
import warnings

import numpy as np
import pytest

from vbident.csvfiles import write_responses_csv
from vbident.errors import DataFileError
from vbident.measured import Measured, MeasuredDataWarning, read_measured_csv

T_SIM = np.arange(11) * 0.01          # simulation output times 0 .. 0.1 s, dt = 0.01 s


def _file(tmp_path, text, name="meas.csv"):
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8", newline="")
    return p


def _table(cols: dict[str, np.ndarray]) -> str:
    names = list(cols)
    rows = [",".join(names)]
    for i in range(len(cols[names[0]])):
        rows.append(",".join(repr(float(cols[n][i])) for n in names))
    return "\n".join(rows) + "\n"


def _good(**extra):
    """A file on the simulation grid: time, a (mm-size displacement in m), b, plus extras."""
    cols = {"time": T_SIM, "a": 1e-3 * (1 + T_SIM), "b": 2e-3 * np.cos(T_SIM)}
    cols.update(extra)
    return _table(cols)


def _error(path, names=("a",), time=T_SIM, **kw) -> str:
    with pytest.raises(DataFileError) as exc:
        read_measured_csv(path, names, time, **kw)
    msg = str(exc.value)
    assert repr(str(path)) in msg, msg          # every message names the file
    return msg


# ---------------------------------------------------------------- round trip and resampling

def test_round_trip_with_the_writer(tmp_path):
    dt = 0.0005
    t = np.arange(2001) * dt                   # 0 .. 1 s
    v = np.vstack([3e-3 * np.sin(2 * np.pi * 2.3 * t),
                   0.7 * np.cos(2 * np.pi * 11.0 * t) + 0.1,
                   4e-5 * np.sin(2 * np.pi * 1.1 * t) ** 2 + 1e-6])
    names = ["disp_mid", "acc_mid", "strain_q"]
    path = write_responses_csv(tmp_path / "sim.csv", t, names, v)

    with warnings.catch_warnings():
        warnings.simplefilter("error")          # finer data or the same grid: no warning
        same = read_measured_csv(path, names, t,
                                 kinds=["displacement", "acceleration", "strain"])
        coarse_sim = np.arange(1001) * 0.001
        half = read_measured_csv(path, names, coarse_sim)

    assert isinstance(same, Measured)
    assert same.names == tuple(names)
    assert same.source == str(path)
    assert same.original_dt == pytest.approx(dt, rel=1e-9)
    assert same.values.shape == (3, t.size)
    np.testing.assert_array_equal(same.time, t)
    # the writer keeps 11 significant digits (%.10e)
    np.testing.assert_allclose(same.values, v, rtol=6e-11, atol=1e-15)

    assert half.values.shape == (3, coarse_sim.size)
    np.testing.assert_array_equal(half.time, coarse_sim)
    np.testing.assert_allclose(half.values, same.values[:, ::2], rtol=0, atol=1e-12)  # shared t
    np.testing.assert_allclose(half.values, v[:, ::2], rtol=6e-11, atol=1e-15)
    assert half.original_dt == pytest.approx(dt, rel=1e-9)


def test_interpolation_of_a_linear_function(tmp_path):
    # file on an offset, non-commensurate grid; a linear signal is interpolated exactly
    tf = -0.003 + np.arange(200) * 0.0007
    a, b = 2e-3, 3e-3
    path = write_responses_csv(tmp_path / "lin.csv", tf, ["lin"], [a + b * tf])
    t = np.arange(101) * 0.001                  # 0 .. 0.1 s; the file is finer: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = read_measured_csv(path, ["lin"], t)
    np.testing.assert_allclose(m.values[0], a + b * t, rtol=0, atol=1e-12)
    assert m.original_dt == pytest.approx(0.0007, rel=1e-9)


def test_extra_columns_ignored_and_names_order_respected(tmp_path):
    t = np.arange(301) * 0.001
    cols = {"time": t, "x1": 1e-3 + 0 * t, "x2": 2e-3 + t, "x3": 3e-3 - t}
    text = _table(cols).splitlines()
    # an extra column that is not even numeric, between wanted ones
    text = [text[0] + ",label"] + [r + ",car" for r in text[1:]]
    path = _file(tmp_path, "\n".join(text) + "\n")
    m = read_measured_csv(path, ["x3", "x1"], t)
    assert m.names == ("x3", "x1")
    np.testing.assert_allclose(m.values[0], 3e-3 - t, atol=1e-15)
    np.testing.assert_allclose(m.values[1], 1e-3, atol=1e-15)


def test_spaces_crlf_bom_blank_lines_and_trailing_newlines(tmp_path):
    body = _good().replace(",", ", ").replace("\n", "\r\n")
    path = _file(tmp_path, b"\xef\xbb\xbf" + (body + "\r\n\r\n  \n").encode())
    m = read_measured_csv(path, ["b", "a"], T_SIM)
    np.testing.assert_allclose(m.values[1], 1e-3 * (1 + T_SIM), atol=1e-15)
    np.testing.assert_allclose(m.values[0], 2e-3 * np.cos(T_SIM), atol=1e-15)
    # no trailing newline at all
    path2 = _file(tmp_path, _good().rstrip("\n"), "nonl.csv")
    assert read_measured_csv(path2, ["a"], T_SIM).values.shape == (1, T_SIM.size)


def test_coverage_tolerance_of_half_a_file_sample(tmp_path):
    # file dt 0.004; it starts 0.0019 s late and ends 0.0019 s early: within the tolerance
    tf = 0.0019 + np.arange(25) * 0.004        # 0.0019 .. 0.0979
    path = _file(tmp_path, _table({"time": tf, "a": 1e-3 + tf}))
    t = np.arange(50) * 0.002                  # 0 .. 0.098, dt 0.002 (file 2x coarser)
    with pytest.warns(MeasuredDataWarning):
        m = read_measured_csv(path, ["a"], t)
    assert m.values[0, 0] == pytest.approx(1e-3 + tf[0])      # end value held
    assert m.values[0, -1] == pytest.approx(1e-3 + tf[-1])


# ---------------------------------------------------------------- the coarse-data warning

def test_coarse_data_warns(tmp_path):
    tf = np.arange(26) * 0.004
    path = _file(tmp_path, _table({"time": tf, "a": 1e-3 * np.sin(30 * tf) + 2e-3}))
    t = np.arange(101) * 0.001
    with pytest.warns(MeasuredDataWarning, match=r"coarser than the simulation") as rec:
        m = read_measured_csv(path, ["a"], t)
    msg = str(rec[0].message)
    assert "0.004 s" in msg and "0.001 s" in msg and "peaks" in msg and "accelerations" in msg
    assert issubclass(MeasuredDataWarning, UserWarning)
    assert m.original_dt == pytest.approx(0.004)


def test_slightly_coarser_data_does_not_warn(tmp_path):
    tf = np.arange(80) * 0.0014               # 1.4x the simulation dt: below the 1.5x threshold
    path = _file(tmp_path, _table({"time": tf, "a": 1e-3 + tf}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_measured_csv(path, ["a"], np.arange(101) * 0.001)


# ---------------------------------------------------------------- errors and their messages

def test_missing_file(tmp_path):
    msg = _error(tmp_path / "nope.csv")
    assert "does not exist" in msg
    msg = _error(tmp_path)                     # a directory
    assert "is a folder, not a file" in msg


def test_not_utf8(tmp_path):
    path = _file(tmp_path, b"time,a\n0,1\n0.01,\xff\xfe2\n")
    msg = _error(path)
    assert "not UTF-8 text" in msg and "0xff" in msg and "line 3" in msg


@pytest.mark.parametrize("text", ["", "\n\n  \n"])
def test_empty_file(tmp_path, text):
    msg = _error(_file(tmp_path, text))
    assert "the file is empty" in msg and "time,<channel>" in msg


def test_no_header(tmp_path):
    path = _file(tmp_path, "0.0,1e-3\n0.01,2e-3\n0.02,3e-3\n")
    msg = _error(path)
    assert "has no header" in msg and "'0.0,1e-3'" in msg and "'time,<channel>,...'" in msg


@pytest.mark.parametrize("first, hint", [("t", ""), ("# time", "remove the leading '#'"),
                                         ("Time", "named exactly 'time'"),
                                         ("time_s", "named exactly 'time'")])
def test_header_without_time_first(tmp_path, first, hint):
    path = _file(tmp_path, _good().replace("time", first, 1))
    msg = _error(path)
    assert f"the first column of the header must be 'time', got {first!r}" in msg
    assert hint in msg


def test_time_not_first(tmp_path):
    path = _file(tmp_path, "a,time\n1,0\n2,0.01\n3,0.02\n")
    msg = _error(path)
    assert "must be 'time', got 'a'" in msg


def test_duplicated_column(tmp_path):
    path = _file(tmp_path, _good(a2=T_SIM).replace(",a2", ",a"))
    msg = _error(path)
    assert "column name 'a' appears twice" in msg and "columns 2 and 4" in msg
    assert "must be unique" in msg


def test_empty_column_name(tmp_path):
    path = _file(tmp_path, _good().replace(",b", ","))
    msg = _error(path)
    assert "header column 3 has an empty name" in msg


def test_missing_channel_lists_columns_and_suggests(tmp_path):
    path = _file(tmp_path, _table({"time": T_SIM, "midspan_acc": 1 + T_SIM, "quarter": T_SIM + 1}))
    msg = _error(path, names=["midspan_ac"])
    assert "no column 'midspan_ac'" in msg
    assert "'time', 'midspan_acc', 'quarter'" in msg
    assert "did you mean 'midspan_acc'?" in msg
    msg = _error(path, names=["zzz"])
    assert "no column 'zzz'" in msg and "did you mean" not in msg


def test_non_numeric_cell(tmp_path):
    lines = _good().splitlines()
    cells = lines[4].split(",")
    cells[2] = "1.2.3"
    lines[4] = ",".join(cells)
    path = _file(tmp_path, "\n".join(lines) + "\n")
    msg = _error(path, names=["a", "b"])
    assert "line 5, column 'b': '1.2.3' is not a number" in msg
    # the same cell in a column that is not asked for is ignored
    assert read_measured_csv(path, ["a"], T_SIM).values.shape == (1, 11)


def test_empty_cell_and_ragged_row(tmp_path):
    lines = _good().splitlines()
    c = lines[3].split(",")
    lines[3] = ",".join([c[0], "", c[2]])
    msg = _error(_file(tmp_path, "\n".join(lines) + "\n"))
    assert "line 4, column 'a': an empty cell is not a number" in msg

    lines = _good().splitlines()
    lines[6] = lines[6].rsplit(",", 1)[0]
    msg = _error(_file(tmp_path, "\n".join(lines) + "\n", "ragged.csv"))
    assert "line 7 has 2 cells but the header (line 1) has 3 columns" in msg


def test_underscore_numbers_refused(tmp_path):
    lines = _good().splitlines()
    c = lines[2].split(",")
    lines[2] = ",".join([c[0], "1_0", c[2]])
    msg = _error(_file(tmp_path, "\n".join(lines) + "\n"))
    assert "line 3, column 'a': '1_0' is not a number" in msg


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN"])
def test_nan_or_inf_in_a_channel(tmp_path, bad):
    lines = _good().splitlines()
    c = lines[8].split(",")
    lines[8] = ",".join([c[0], bad, c[2]])
    msg = _error(_file(tmp_path, "\n".join(lines) + "\n"))
    assert f"line 9, column 'a': value {bad!r} is not finite" in msg
    assert "NaN and inf are not allowed" in msg


def test_nan_in_time(tmp_path):
    lines = _good().splitlines()
    c = lines[2].split(",")
    lines[2] = ",".join(["nan", c[1], c[2]])
    msg = _error(_file(tmp_path, "\n".join(lines) + "\n"))
    assert "line 3, column 'time': value 'nan' is not finite" in msg


@pytest.mark.parametrize("n", [0, 1, 2])
def test_fewer_than_three_rows(tmp_path, n):
    text = "\n".join(_good().splitlines()[:1 + n]) + "\n"
    msg = _error(_file(tmp_path, text), time=np.array([0.0, 0.01]))
    assert f"has {n} data rows; at least 3 are needed" in msg


@pytest.mark.parametrize("t5", [0.03, 0.025])     # repeated, then going back
def test_time_not_strictly_increasing(tmp_path, t5):
    tf = T_SIM.copy()
    tf[4] = t5                                      # data row 5 is line 6 of the file
    path = _file(tmp_path, _table({"time": tf, "a": 1e-3 + tf}))
    msg = _error(path)
    assert (f"line 6, column 'time': {t5:g} s does not come after 0.03 s (line 5); "
            "time must be strictly increasing") in msg


def test_time_range_not_covering(tmp_path):
    tf = 0.02 + np.arange(20) * 0.004              # 0.02 .. 0.096
    path = _file(tmp_path, _table({"time": tf, "a": 1e-3 + tf}))
    msg = _error(path)
    assert "covers 0.02 .. 0.096 s but the simulation needs 0 .. 0.1 s" in msg
    assert "tolerance half its sample interval, 0.002 s, at each end" in msg
    # ends just beyond the tolerance: 0.0021 s early
    tf = np.arange(25) * 0.004                     # 0 .. 0.096, simulation to 0.0981
    path = _file(tmp_path, _table({"time": tf, "a": 1e-3 + tf}), "short.csv")
    msg = _error(path, time=np.linspace(0, 0.0981, 11))
    assert "covers 0 .. 0.096 s but the simulation needs 0 .. 0.0981 s" in msg


def test_constant_zero_channel(tmp_path):
    path = _file(tmp_path, _good(z=0 * T_SIM))
    msg = _error(path, names=["a", "z"])
    assert "column 'z' is zero in every row" in msg and "cannot be fitted" in msg
    # zero over the simulated duration, non-zero only after it
    tf = np.arange(21) * 0.01
    path = _file(tmp_path, _table({"time": tf, "z": np.where(tf > 0.15, 1e-3, 0.0)}), "late.csv")
    msg = _error(path, names=["z"])
    assert "column 'z' is zero over the simulated duration 0 .. 0.1 s" in msg


def test_bad_arguments_are_value_errors(tmp_path):
    path = _file(tmp_path, _good())
    with pytest.raises(ValueError, match="kinds has 1 entries but names has 2"):
        read_measured_csv(path, ["a", "b"], T_SIM, kinds=["strain"])
    with pytest.raises(ValueError, match="kind 'velocity' is not one of displacement"):
        read_measured_csv(path, ["a"], T_SIM, kinds=["velocity"])
    with pytest.raises(ValueError, match="at least 2 output times"):
        read_measured_csv(path, ["a"], np.array([0.0]))


# ---------------------------------------------------------------- unit sanity

def _signal(rms):
    t = np.arange(100) * 0.001
    return t, rms * np.sqrt(2) * np.sin(2 * np.pi * 10 * t)   # exactly 1 period: RMS = rms


def _units_file(tmp_path, rms, name="u.csv"):
    t, v = _signal(rms)
    return t, _file(tmp_path, _table({"time": t, "s": v}), name)


def test_plausible_magnitudes_pass_silently(tmp_path):
    for kind, rms in [("displacement", 3e-3), ("acceleration", 0.5), ("strain", 3e-5)]:
        t, path = _units_file(tmp_path, rms, f"{kind}.csv")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            read_measured_csv(path, ["s"], t, kinds=[kind])


def test_displacement_in_millimetres_is_an_error(tmp_path):
    t, path = _units_file(tmp_path, 15.0)         # 15 "m" RMS: 15 mm written as millimetres
    msg = _error(path, names=["s"], time=t, kinds=["displacement"])
    assert "column 's' (displacement) has RMS 15" in msg
    assert "plausible range 1e-06 .. 0.2 m" in msg
    assert "values look like millimetres: convert to metres" in msg


def test_displacement_in_micrometres_is_an_error(tmp_path):
    t, path = _units_file(tmp_path, 3000.0)
    msg = _error(path, names=["s"], time=t, kinds=["displacement"])
    assert "values look like micrometres: convert to metres (multiply by 1e-6)" in msg


def test_strain_in_microstrain_is_an_error(tmp_path):
    t, path = _units_file(tmp_path, 40.0)         # 40 microstrain
    msg = _error(path, names=["s"], time=t, kinds=["strain"])
    assert "column 's' (strain) has RMS 40" in msg
    assert "values look like microstrain: multiply by 1e-6" in msg


def test_acceleration_in_mm_per_s2_is_an_error(tmp_path):
    t, path = _units_file(tmp_path, 2000.0)
    msg = _error(path, names=["s"], time=t, kinds=["acceleration"])
    assert "values look like mm/s^2" in msg


def test_far_too_small_is_an_error(tmp_path):
    t, path = _units_file(tmp_path, 1e-9)
    msg = _error(path, names=["s"], time=t, kinds=["displacement"])
    assert "far below the plausible range 1e-06 .. 0.2 m" in msg and "must be in m" in msg


@pytest.mark.parametrize("kind, rms, hint", [
    ("displacement", 0.5, "if the values are in millimetres"),   # 2.5x above the range
    ("displacement", 1e-7, ""),                                   # 10x below
    ("acceleration", 200.0, ""),                                  # 4x above
    ("strain", 0.02, ""),                                         # 4x above
])
def test_borderline_magnitudes_warn(tmp_path, kind, rms, hint):
    t, path = _units_file(tmp_path, rms)
    with pytest.warns(MeasuredDataWarning, match=re.escape(f"column 's' ({kind}) has RMS")) as rec:
        m = read_measured_csv(path, ["s"], t, kinds=[kind])
    msg = str(rec[0].message)
    assert "outside the plausible range" in msg and hint in msg
    assert m.values.shape == (1, t.size)


def test_units_checked_per_channel_with_its_kind(tmp_path):
    t, d = _signal(2e-3)
    _, s = _signal(50.0)                           # microstrain in the second channel
    path = _file(tmp_path, _table({"time": t, "d": d, "e": s}))
    read_measured_csv(path, ["d"], t, kinds=["displacement"])
    msg = _error(path, names=["d", "e"], time=t, kinds=["displacement", "strain"])
    assert "column 'e' (strain)" in msg and "microstrain" in msg


# regression cases of issue 18's fuzzing: each crashed with a Python traceback
def test_a_file_of_only_commas_is_a_data_file_error(tmp_path):
    path = tmp_path / "commas.csv"
    path.write_text(",,,\n,,,\n,,,\n")
    with pytest.raises(DataFileError, match="has no header and no values"):
        read_measured_csv(path, ["S5_d"], np.arange(0, 1, 0.001))


def test_a_channel_of_1e_200_values_is_refused_by_the_units_check(tmp_path):
    t = np.arange(0, 1.0, 0.001)
    path = tmp_path / "tiny.csv"
    path.write_text("time,S5_d\n" + "".join(f"{x},1e-200\n" for x in t))
    with pytest.raises(DataFileError, match="far below the plausible range"):
        read_measured_csv(path, ["S5_d"], t, kinds=["displacement"])


def test_response_files_refuse_nan_and_names_that_break_the_header(tmp_path):
    from vbident.csvfiles import write_responses_csv
    from vbident.errors import InputError
    t = np.arange(3) * 0.1
    with pytest.raises(InputError, match="non-finite values"):
        write_responses_csv(tmp_path / "a.csv", t, ["d"], np.array([[0.0, np.nan, 1.0]]))
    with pytest.raises(InputError, match="not allowed in a CSV header"):
        write_responses_csv(tmp_path / "b.csv", t, ["truck,1\nx"], np.zeros((1, 3)))
    assert not (tmp_path / "a.csv").exists() and not (tmp_path / "b.csv").exists()
