"""The ``vbident`` command line (README.md, "Use"): outputs of ``simulate`` and ``demo``,
``--help`` everywhere, and bad input -> one message on stderr, exit code 2, never a traceback.

Most tests run the typer app in-process with ``CliRunner`` (fast); a few run the installed
console script in a subprocess to prove what a user's shell sees.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import vbident
from vbident.cli import app

EXAMPLE = Path(vbident.__file__).parent / "examples" / "yang_yau.toml"
DT = 0.001                                  # [simulation] dt of the example
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ENV = {"COLUMNS": "200", "NO_COLOR": "1"}  # wide, plain output: rich tables and help stay on one line


def run(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args], env=ENV)


@pytest.fixture(autouse=True)
def kernels_cached(monkeypatch):
    """In-process runs see the kernels as cached (whether this process compiled them first or
    not), so that stderr holds only what the command itself says."""
    from vbident import integrate

    monkeypatch.setattr(integrate, "version_cached", lambda dispatcher: True)
    monkeypatch.setattr(integrate, "COMPILE_NOTICE", None)


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def assert_input_error(result, *parts: str) -> str:
    """Exit code 2, a message on stderr naming ``parts``, nothing escaped."""
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr, result.exception)
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.stderr + result.stdout
    for p in parts:
        assert p in result.stderr, f"{p!r} not in stderr:\n{result.stderr}"
    return result.stderr


@pytest.fixture(scope="module")
def clean_csv(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clean") / "clean.csv"
    result = run("simulate", EXAMPLE, "-o", out)
    assert result.exit_code == 0, (result.stdout, result.stderr, result.exception)
    return out


@pytest.fixture
def bad_scenario(tmp_path) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(EXAMPLE.read_text().replace("length = 25.0", "lenght = 25.0"))
    return path


# ============================================================================= simulate
def test_simulate_writes_header_and_time_column(clean_csv):
    header, data = read_csv(clean_csv)
    assert header == ["time", "mid_d", "mid_a", "mid_e"]
    assert data.shape == (901, 4)                      # 0 .. 0.9 s at 1 ms
    t = data[:, 0]
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), DT, rtol=1e-8)
    assert np.all(np.isfinite(data))
    assert -data[:, 1].min() == pytest.approx(2.407e-3, rel=2e-3)   # the benchmark's peak


def test_simulate_reports_what_it_wrote(tmp_path):
    out = tmp_path / "r.csv"
    result = run("simulate", EXAMPLE, "-o", out)
    assert result.exit_code == 0
    assert str(out) in result.stdout
    assert "901 samples x 3 sensors" in result.stdout
    assert result.stderr == ""


def test_a_run_that_compiles_the_kernel_says_so_on_stderr(tmp_path, monkeypatch):
    from vbident import integrate

    monkeypatch.setattr(integrate, "version_cached", lambda dispatcher: False)
    result = run("simulate", EXAMPLE, "-o", tmp_path / "r.csv")
    assert result.exit_code == 0
    assert "compiling the exact simulation kernel (once per installation" in result.stderr
    assert "compiling" not in result.stdout


def test_noise_is_reproducible_and_has_the_requested_level(tmp_path, clean_csv):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for out in (a, b):
        result = run("simulate", EXAMPLE, "-o", out, "--noise", "0.05", "--seed", "3")
        assert result.exit_code == 0, (result.stderr, result.exception)
    assert a.read_bytes() == b.read_bytes()

    header, noisy = read_csv(a)
    _, clean = read_csv(clean_csv)
    assert header == ["time", "mid_d", "mid_a", "mid_e"]
    np.testing.assert_array_equal(noisy[:, 0], clean[:, 0])         # time is not noisy
    diff = noisy[:, 1:] - clean[:, 1:]
    assert np.all(np.abs(diff).max(axis=0) > 0)
    rms = lambda v: np.sqrt(np.mean(v**2, axis=0))                  # noqa: E731
    ratio = rms(diff) / rms(clean[:, 1:])
    # noise = 0.05 * RMS(clean) * N(0, 1) per sample (docs/scenario.md). Over n = 901 samples the RMS
    # of N(0, 1) draws has a relative standard error of 1/sqrt(2n) = 2.4 %; +-15 % is > 6 sigma,
    # so the check holds for any seed yet catches a wrong scale (e.g. std instead of RMS of a
    # signal with a large static part, or a level taken as a percentage).
    np.testing.assert_allclose(ratio, 0.05, rtol=0.15)
    # the channels get independent noise
    z = diff / rms(clean[:, 1:])
    assert abs(np.corrcoef(z.T)[0, 1]) < 0.2


def test_other_seed_gives_other_noise(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    run("simulate", EXAMPLE, "-o", a, "--noise", "0.05", "--seed", "3")
    run("simulate", EXAMPLE, "-o", b, "--noise", "0.05", "--seed", "4")
    assert read_csv(a)[1][:, 1:].tolist() != read_csv(b)[1][:, 1:].tolist()


def test_noise_without_seed(tmp_path):
    out = tmp_path / "n.csv"
    result = run("simulate", EXAMPLE, "-o", out, "--noise", "0.05")
    assert_input_error(result, "--noise", "--seed")
    assert not out.exists()


@pytest.mark.parametrize("level", ["-0.1", "nan"])
def test_noise_level_out_of_range(tmp_path, level):
    result = run("simulate", EXAMPLE, "-o", tmp_path / "n.csv", "--noise", level, "--seed", "1")
    assert_input_error(result, "--noise", level)


def test_negative_noise_seed(tmp_path):
    result = run("simulate", EXAMPLE, "-o", tmp_path / "n.csv", "--noise", "0.05", "--seed", "-1")
    assert_input_error(result, "--seed", "-1")


def test_plot_writes_a_png(tmp_path):
    out, png = tmp_path / "r.csv", tmp_path / "r.png"
    result = run("simulate", EXAMPLE, "-o", out, "--plot", png)
    assert result.exit_code == 0, (result.stderr, result.exception)
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    assert png.stat().st_size > 5000                    # a figure, not an empty file
    assert out.exists()


def test_plot_into_missing_folder(tmp_path):
    result = run("simulate", EXAMPLE, "-o", tmp_path / "r.csv", "--plot", tmp_path / "no" / "r.png")
    assert_input_error(result, "--plot")


def test_plot_with_wrong_suffix(tmp_path):
    result = run("simulate", EXAMPLE, "-o", tmp_path / "r.csv", "--plot", tmp_path / "r.txt")
    assert_input_error(result, "--plot", ".png")


# ============================================================================= bad input
def test_bad_scenario(bad_scenario, tmp_path):
    out = tmp_path / "r.csv"
    result = run("simulate", bad_scenario, "-o", out)
    err = assert_input_error(result, str(bad_scenario), "bridge", "'lenght'", "did you mean 'length'?")
    assert err.startswith("error: ")
    assert result.stdout == ""
    assert not out.exists()


def test_missing_scenario_file(tmp_path):
    missing = tmp_path / "absent.toml"
    result = run("simulate", missing, "-o", tmp_path / "r.csv")
    assert_input_error(result, str(missing), "does not exist")


def test_profile_too_short_is_an_input_error(tmp_path):
    """A DataFileError raised during the simulation (not at load) is still a clean exit 2."""
    (tmp_path / "road.csv").write_text("x,elevation\n" + "".join(f"{x},0.0\n" for x in range(11)))
    scenario = tmp_path / "s.toml"
    scenario.write_text(EXAMPLE.read_text().replace('kind = "smooth"',
                                                    'kind = "profile"\nfile = "road.csv"'))
    result = run("simulate", scenario, "-o", tmp_path / "r.csv")
    assert_input_error(result, "road.csv")


def test_output_must_be_csv(tmp_path):
    result = run("simulate", EXAMPLE, "-o", tmp_path / "r.txt")
    assert_input_error(result, "--output", "r.txt", ".csv")


def test_output_folder_must_exist(tmp_path):
    result = run("simulate", EXAMPLE, "-o", tmp_path / "nowhere" / "r.csv")
    assert_input_error(result, "--output", "nowhere", "does not exist")


def test_missing_output_option():
    result = run("simulate", EXAMPLE)
    assert result.exit_code == 2
    assert "--output" in result.stderr
    assert "Traceback" not in result.stderr


# ============================================================================= demo and help
def test_demo_identifies_the_papers_vehicle(tmp_path, monkeypatch):
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    result = run("demo", "--noise", "0.05", "--seed", "1")
    assert result.exit_code == 0, (result.stderr, result.exception)
    rows = {line.split("│")[2].strip(): line for line in result.stdout.splitlines()
            if line.count("│") >= 8 and line.split("│")[2].strip() in ("mass", "stiffness", "damping")}
    assert set(rows) == {"mass", "stiffness", "damping"}, result.stdout
    for name in ("mass", "stiffness"):                     # M and K within 5 % at 5 % noise
        error = float(rows[name].split("│")[7])
        assert error < 5.0, rows[name]
    assert "gross vehicle weight" in result.stdout


@pytest.mark.parametrize("command,expected", [
    ([], ["simulate", "demo"]),
    (["simulate"], ["--output", "--noise", "--seed", "--plot"]),
    (["demo"], ["--noise", "--seed", "paper"]),
])
def test_help(command, expected):
    result = run(*command, "--help")
    assert result.exit_code == 0, (result.stdout, result.stderr)
    assert "Usage" in result.stdout
    for word in expected:
        assert word in result.stdout


def test_unknown_command():
    result = run("simulat")
    assert result.exit_code == 2
    assert "Traceback" not in result.stderr + result.stdout


# ============================================================================= real processes
def _console_script() -> Path:
    exe = Path(sys.executable).parent / ("vbident.exe" if os.name == "nt" else "vbident")
    assert exe.exists(), f"console script not installed next to {sys.executable}"
    return exe


def _subprocess(args, cwd: Path):
    env = {**os.environ, **ENV}
    return subprocess.run(args, capture_output=True, text=True, timeout=120, cwd=cwd, env=env)


def test_console_script_bad_scenario(bad_scenario, tmp_path):
    proc = _subprocess([str(_console_script()), "simulate", str(bad_scenario), "-o", "r.csv"], tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr + proc.stdout
    assert proc.stderr.startswith("error: ")
    assert "did you mean 'length'?" in proc.stderr
    assert proc.stdout == ""
    assert not (tmp_path / "r.csv").exists()


def test_module_missing_scenario(tmp_path):
    proc = _subprocess([sys.executable, "-m", "vbident.cli", "simulate", "absent.toml", "-o", "r.csv"],
                       tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip() == "error: absent.toml: the scenario file does not exist"


def test_console_script_simulate(tmp_path):
    proc = _subprocess([str(_console_script()), "simulate", str(EXAMPLE), "-o", "r.csv"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert read_csv(tmp_path / "r.csv")[0] == ["time", "mid_d", "mid_a", "mid_e"]


def test_help_texts_keep_their_toml_table_names():
    """rich markup would eat '[identify]' and '[[vehicles]]' unless escaped."""
    from typer.testing import CliRunner

    from vbident.cli import app

    def help_of(cmd):                                   # the text without the box and line breaks
        return re.sub(r"[│\s]+", " ", CliRunner().invoke(app, [cmd, "--help"]).output)

    text = help_of("identify")
    assert "Identify the [identify] parameters" in text and "override [identify] seed" in text
    assert "only its [bridge] is used" in help_of("modes")
    assert "one [[vehicles]] template per axle configuration and [identify]" in help_of("monitor")


def test_identify_settings_that_do_not_go_together_name_the_file_and_table(tmp_path, clean_csv):
    """Settings refused by vbident.identify.Settings come back as the scenario's own error
    (BuiltScenario.identification raises ScenarioError), not as a ValueError the CLI catches."""
    text = (EXAMPLE.parent / "paper_identify.toml").read_text()
    text = text.replace("[identify]\n", "[identify]\nnoise_target = 1.05\ncontinuation = [4.0, 8.0]\n", 1)
    scen = tmp_path / "both.toml"
    scen.write_text(text)
    result = run("identify", scen, "--measured", clean_csv, "-o", tmp_path / "r.json")
    assert_input_error(result, str(scen), "identify:", "noise_target is not available with continuation")


def test_sensitivity_of_a_parameter_at_zero_is_an_input_error(tmp_path):
    """The library's argument errors are InputError (a VbidentError): the CLI reports them with
    exit code 2 and no traceback, without catching ValueError itself."""
    text = (EXAMPLE.parent / "paper_identify.toml").read_text()
    scen = tmp_path / "zero.toml"
    scen.write_text(text.replace("damping = 500.0", "damping = 0.0", 1))
    result = run("sensitivity", scen, "-o", tmp_path / "s.png")
    assert_input_error(result, "nominal value 0")


def test_a_simulation_that_overflows_writes_no_file_of_nan(tmp_path):
    """youngs_modulus = second_moment = 1e300 once gave exit 0 and a CSV of NaN (issue 18)."""
    text = EXAMPLE.read_text()
    text = re.sub(r"youngs_modulus = [^\n]+", "youngs_modulus = 1e300", text, count=1)
    text = re.sub(r"second_moment = [^\n]+", "second_moment = 1e300", text, count=1)
    scen = tmp_path / "huge.toml"
    scen.write_text(text)
    out = tmp_path / "h.csv"
    result = run("simulate", scen, "-o", out)
    # refused when the scenario is built, before anything is simulated (the CSV writer's refusal
    # of non-finite columns stays as a second line of defence: tests/test_measured.py)
    assert_input_error(result, "bridge: the natural frequencies are not finite", "youngs_modulus")
    assert not out.exists()
