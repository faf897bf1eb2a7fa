"""vbident.plots: every plot function draws into the caller's axes (or a new figure), returns
the figure, writes a PNG only when given a path, and never changes matplotlib's backend; the
old save-to-file entry points (sensitivity.plot_sensitivity, identify.corner_plot) still work."""

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from vbident import plots
from vbident.bridge import BeamBridge
from vbident.sensitivity import SensitivityResult

ROOT = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"

T = np.linspace(0.0, 2.0, 201)
RESPONSES = [("mid_d", "displacement", np.sin(3 * T)), ("mid_a", "acceleration", np.cos(5 * T)),
             ("mid_e", "strain", T ** 2)]
FITS = [(n, k, v, 1.01 * v) for n, k, v in RESPONSES[:2]]
HISTORY = list(np.geomspace(1.0, 1e-6, 20))
ROWS = [dict(table=table, case=case, response=resp, vehicle=v, parameter=p, true=true,
             identified=true * 1.02, error_pct=2.0, paper_error_pct=None, relative_std=0.1)
        for table in ("2", "6") for case in ("c1", "c2") for resp in ("deflection", "strain")
        for v in ((0, 1) if table == "6" else (0,)) for p, true in (("M", 5000.0), ("K", 1e6))]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _beam():
    return BeamBridge(length=20.0, youngs_modulus=3e10, second_moment=0.5, mass_per_length=1e4, modes=5)


def _sensitivity():
    nominal = np.stack([v for _, _, v in RESPONSES])
    return SensitivityResult(time=T, sensor_names=tuple(n for n, _, _ in RESPONSES),
                             sensor_kinds=tuple(k for _, k, _ in RESPONSES),
                             parameters=((0, "mass"), (0, "stiffness")), values=np.ones(2), step=0.1,
                             nominal=nominal, perturbed=np.stack([nominal * 1.05, nominal * 1.001]),
                             labels=("mass", "stiffness"))


def _posterior():
    rng = np.random.default_rng(0)
    return SimpleNamespace(names=((0, "mass"), (0, "stiffness")),
                           samples=rng.normal(size=(2000, 2)) * [50.0, 1e4] + [5000.0, 1e6])


# every plot function, called without axes, as (name, call(path))
CALLS = {
    "responses": lambda path: plots.plot_responses(T, RESPONSES, title="r", path=path),
    "mode_shapes": lambda path: plots.plot_mode_shapes(_beam(), path=path),
    "identification": lambda path: plots.plot_identification(T, FITS, HISTORY, title="i", path=path),
    "sensitivity": lambda path: plots.plot_sensitivity(_sensitivity(), path=path),
    "corner": lambda path: plots.plot_corner(_posterior(), [5000.0, 1e6], title="c", path=path),
    "reproduction_table": lambda path: plots.plot_reproduction_table(ROWS, "6", path=path),
    "gross_weights": lambda path: plots.plot_gross_weights([2e5, 3e5, 3.1e5], path=path),
    "weight_errors": lambda path: plots.plot_weight_errors([1.0, -2.0, 0.5], [3.0, -4.0], path=path),
}


def test_every_public_plot_function_is_exercised():
    assert {n for n in plots.__all__ if n.startswith("plot_")} == {f"plot_{n}" for n in CALLS}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_saving_writes_a_png(name, tmp_path):
    path = tmp_path / f"{name}.png"
    fig = CALLS[name](path)
    assert isinstance(fig, matplotlib.figure.Figure)
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 5_000


@pytest.mark.parametrize("name", sorted(CALLS))
def test_without_a_path_nothing_is_written_and_pyplot_knows_nothing(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = plt.get_fignums()
    fig = CALLS[name](None)
    assert isinstance(fig, matplotlib.figure.Figure) and fig.axes
    assert list(tmp_path.iterdir()) == []
    assert plt.get_fignums() == before                  # a new figure is not registered with pyplot


def test_responses_into_given_axes(tmp_path):
    fig, axes = plt.subplots(3, 1)
    assert plots.plot_responses(T, RESPONSES, axes=axes, path=tmp_path / "r.png") is fig
    assert [len(ax.lines) for ax in axes] == [1, 1, 1]
    assert [ax.get_ylabel() for ax in axes] == ["mid_d\n[m]", "mid_a\n[m/s²]", "mid_e\n[–]"]
    assert axes[-1].get_xlabel() == "time [s]"
    np.testing.assert_array_equal(axes[1].lines[0].get_ydata(), RESPONSES[1][2])
    assert (tmp_path / "r.png").read_bytes()[:8] == PNG


def test_wrong_number_of_axes_is_refused():
    fig, axes = plt.subplots(2, 1)
    with pytest.raises(ValueError, match="axes: 2 given, 3 needed"):
        plots.plot_responses(T, RESPONSES, axes=axes)
    with pytest.raises(ValueError, match="axes: 2 given, 3 needed"):
        plots.plot_identification(T, FITS, HISTORY, axes=axes)


def test_mode_shapes_into_a_grid_switch_off_the_spare_axes():
    fig, axes = plt.subplots(2, 3)
    assert plots.plot_mode_shapes(_beam(), list("abcde"), n=5, axes=axes) is fig
    flat = axes.ravel()
    assert all(len(ax.lines) == 2 for ax in flat[:5]) and not flat[5].axison      # the shape and the zero line
    assert flat[0].get_title().startswith("mode 1: ") and flat[4].get_title().endswith(" Hz, e")


def test_identification_into_given_axes():
    fig, axes = plt.subplots(3, 1)
    assert plots.plot_identification(T, FITS, HISTORY, axes=axes) is fig
    for ax in axes[:2]:
        assert [line.get_label() for line in ax.lines] == ["measured", "reconstructed"]
    assert axes[2].get_yscale() == "log" and len(axes[2].lines[0].get_xdata()) == len(HISTORY)


def test_sensitivity_into_given_axes():
    fig, axes = plt.subplots(4, 1)
    assert plots.plot_sensitivity(_sensitivity(), axes=axes) is fig
    assert [len(ax.lines) for ax in axes[:3]] == [3, 3, 3]                 # nominal + one per parameter
    assert [line.get_label() for line in axes[0].lines] == ["nominal", "mass +10 %", "stiffness +10 %"]
    assert len(axes[3].patches) == 2 * 3                                   # a bar per parameter and sensor
    assert fig.get_suptitle() == ""                                        # the caller's figure: no title unless asked


def test_corner_into_a_given_figure():
    fig = plt.figure()
    assert plots.plot_corner(_posterior(), fig=fig, title="posterior") is fig
    assert len(fig.axes) == 4 and fig.get_suptitle() == "posterior"
    assert fig.axes[2].get_xlabel() == "v0.mass" and fig.axes[2].get_ylabel() == "v0.stiffness"


def test_reproduction_table_into_given_axes():
    fig, ax = plt.subplots()
    assert plots.plot_reproduction_table(ROWS, "6", ax=ax) is fig
    assert ax.get_title() == "Table 6" and len(ax.patches) == 4 * 4        # 4 cases x responses, 4 parameters
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["v0.M", "v0.K", "v1.M", "v1.K"]
    heights = [p.get_height() for p in ax.patches]
    assert heights == pytest.approx([1.02] * 16)


def test_report_histograms_into_given_axes():
    fig, (a, b) = plt.subplots(1, 2)
    assert plots.plot_gross_weights([2e5, 3e5], ax=a) is fig
    assert plots.plot_weight_errors([1.0, -2.0], [3.0], "B-WIM (model lines)", ax=b) is fig
    assert a.get_xlabel() == "identified gross vehicle weight [kN]" and len(a.patches) == 20
    assert sum(p.get_height() for p in a.patches) == 2
    assert [t.get_text() for t in b.get_legend().get_texts()] == ["vbident", "B-WIM (model lines)"]


def test_old_save_to_file_entry_points(tmp_path):
    from vbident.identify import corner_plot
    from vbident.sensitivity import plot_sensitivity
    out = plot_sensitivity(tmp_path / "s.png", _sensitivity(), title="t")
    assert out == tmp_path / "s.png" and out.read_bytes()[:8] == PNG
    assert corner_plot(tmp_path / "c.png", _posterior(), truths=[5000.0, 1e6], title="t") is None
    assert (tmp_path / "c.png").read_bytes()[:8] == PNG


def test_no_library_module_selects_a_backend():
    """Only the command line chooses matplotlib's backend."""
    offenders = [str(p.relative_to(ROOT)) for p in sorted((ROOT / "src" / "vbident").rglob("*.py"))
                 if p.name != "cli.py" and "matplotlib.use(" in p.read_text(encoding="utf-8")]
    assert offenders == []


PROBE = """
import sys
import matplotlib
sys.path.insert(0, {tests!r})
from vbident.monitor import report
from vbident import plots, sensitivity, studies
from vbident.identify import posterior
backend = matplotlib.get_backend()
plots.plot_responses([0.0, 1.0], [("d", "displacement", [0.0, 1.0])])
plots.plot_gross_weights([2e5, 3e5])
pyplot = "matplotlib.pyplot" in sys.modules
import test_plots as t
for name in sorted(t.CALLS):
    t.CALLS[name](None)
print(backend, matplotlib.get_backend(), pyplot)
"""


def test_plot_functions_leave_the_backend_alone(tmp_path):
    """With a backend that is not Agg selected (as a notebook or GUI would), importing the
    library's plotting modules and drawing every plot leaves the backend as it was; the plot
    functions do not need pyplot (only the corner package imports it)."""
    import os
    env = {**os.environ, "MPLBACKEND": "pdf", "NUMBA_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", PROBE.format(tests=str(ROOT / "tests"))], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["pdf", "pdf", "False"]


def test_help_does_not_import_matplotlib():
    code = ("import sys\nfrom typer.testing import CliRunner\nfrom vbident.cli import app\n"
            "assert CliRunner().invoke(app, ['simulate', '--help']).exit_code == 0\n"
            "print(sorted(m for m in ('matplotlib', 'numpy') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_cli_optimizers_are_the_library_ones():
    from vbident.cli import OPTIMIZERS
    from vbident.identify.optimize import OPTIMIZERS as LIBRARY
    assert OPTIMIZERS == LIBRARY


def test_names_with_dollar_signs_are_drawn_as_plain_text(tmp_path):
    """A sensor named like mathtext (issue 18: a traceback at draw time before) is drawn as
    written, in every plot that shows user names, and the figures are written."""
    t = np.linspace(0.0, 1.0, 50)
    name = r"$\frac{x$"
    fig = plots.plot_responses(t, [(name, "displacement", np.sin(t))], title="a $ title $\\alpha",
                               path=tmp_path / "r.png")
    assert fig.axes[0].get_ylabel().startswith(r"\$\frac{x\$") and (tmp_path / "r.png").stat().st_size > 0
    plots.plot_identification(t, [(name, "strain", t, t)], [1.0, 0.5], path=tmp_path / "i.png")
    assert (tmp_path / "i.png").stat().st_size > 0
